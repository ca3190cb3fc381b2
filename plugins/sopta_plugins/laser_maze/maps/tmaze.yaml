# The T-maze of the paper (Provost, Kuipers & Miikkulainen; Figure 5): 10 m x 6 m.
# A 2 m wide horizontal corridor across the top (y = 4..6) and a 2 m wide centre corridor down
# to y = 0 (x = 4..6). The paper gives only the outer size; 2 m corridors are chosen so that the
# start-to-goal path is about 300 primitive actions, as the paper reports (see docs/world.md).
# Units: metres; headings in degrees, 0 = east (+x), counter-clockwise.
name: tmaze
description: "The paper's T-maze: 10 m x 6 m, 2 m corridors, start upper left, goal 0.5 m from the end of the centre corridor"
boundary:
  - [0, 4]
  - [0, 6]
  - [10, 6]
  - [10, 4]
  - [6, 4]
  - [6, 0]
  - [4, 0]
  - [4, 4]
obstacles: []
start: {x: 1.0, y: 5.0, heading_deg: 0.0}
goal: {x: 5.0, y: 0.5}
