# A U-maze (two turns, look-alike corridors): 10 m x 6 m, 1.5 m corridors. The robot starts at
# the west end of the top corridor facing east, runs 8.5 m east, turns south down the east
# corridor, turns west and runs 8.5 m along the bottom corridor to the goal, 0.5 m from its
# west end: a start-to-goal path of about 21.5 m. The top and bottom corridors look alike to
# the laser (1.5 m wide, a wall far ahead), and so do the two turns.
# Units: metres; headings in degrees, 0 = east (+x), counter-clockwise.
name: umaze
description: "A U-maze, 10 m x 6 m, 1.5 m corridors, two turns, a 21.5 m path"
boundary:
  - [0, 0]
  - [10, 0]
  - [10, 6]
  - [0, 6]
  - [0, 4.5]
  - [8.5, 4.5]
  - [8.5, 1.5]
  - [0, 1.5]
obstacles: []
start: {x: 0.75, y: 5.25, heading_deg: 0.0}
goal: {x: 0.5, y: 0.75}
