# A plus-maze: four 2 m wide arms, 4 m long, around a 2 m x 2 m centre; 10 m x 10 m overall.
# The robot starts at the end of the south arm facing north; the goal is 0.5 m from the end of
# the east arm, so the task has one decision (turn right at the centre) like the T-maze.
# Units: metres; headings in degrees, 0 = east (+x), counter-clockwise.
name: plusmaze
description: "A plus-maze, 10 m x 10 m, 2 m arms; start at the south arm's end, goal at the east arm's end"
boundary:
  - [4, 0]
  - [6, 0]
  - [6, 4]
  - [10, 4]
  - [10, 6]
  - [6, 6]
  - [6, 10]
  - [4, 10]
  - [4, 6]
  - [0, 6]
  - [0, 4]
  - [4, 4]
obstacles: []
start: {x: 5.0, y: 1.0, heading_deg: 90.0}
goal: {x: 9.5, y: 5.0}
