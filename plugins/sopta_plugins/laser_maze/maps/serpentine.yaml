# A serpentine maze (four turns, three look-alike corridors): 8 m x 5.5 m, 1.5 m corridors
# separated by 0.5 m walls. The robot starts at the west end of the bottom corridor facing
# east; the path runs east, turns north and west along the middle corridor, turns north and
# east along the top corridor to the goal, 0.5 m from its east end: about 23.5 m. Walls are
# obstacles subtracted from the outer boundary (they touch it).
# Units: metres; headings in degrees, 0 = east (+x), counter-clockwise.
name: serpentine
description: "A serpentine, 8 m x 5.5 m, 1.5 m corridors, four turns, a 23.5 m path"
boundary:
  - [0, 0]
  - [8, 0]
  - [8, 5.5]
  - [0, 5.5]
obstacles:
  - [[0, 1.5], [6.5, 1.5], [6.5, 2.0], [0, 2.0]]
  - [[1.5, 3.5], [8, 3.5], [8, 4.0], [1.5, 4.0]]
start: {x: 0.75, y: 0.75, heading_deg: 0.0}
goal: {x: 7.5, y: 4.75}
