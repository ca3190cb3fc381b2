# A spiral (six left turns, look-alike corridors): 7.5 m x 6.6 m, one wall that winds inwards.
# The robot starts at the west end of the bottom corridor facing east; the path runs east,
# north up the east corridor, west along the top, south down the west corridor, east along the
# inner bottom corridor, north round the end of the inner wall and west along the inner top
# corridor to the goal, 0.5 m from its west end: about 28.5 m along the corridors' centres (a
# grid search finds a shortest free path of over 20 m; tests/test_exploration_maps.py). Every
# turn is a left turn and the corridors are 1.35-1.5 m wide with a wall far ahead, so they look
# alike to the laser. The wall is one obstacle that touches the west boundary.
# Units: metres; headings in degrees, 0 = east (+x), counter-clockwise.
name: spiral
description: "A spiral, 7.5 m x 6.6 m, 1.35-1.5 m corridors, six left turns, a 28.5 m path"
boundary:
  - [0, 0]
  - [7.5, 0]
  - [7.5, 6.6]
  - [0, 6.6]
obstacles:
  - [[0, 1.5], [6, 1.5], [6, 5.1], [1.5, 5.1], [1.5, 3.15], [4.2, 3.15], [4.2, 3.45],
     [1.8, 3.45], [1.8, 4.8], [5.7, 4.8], [5.7, 1.8], [0, 1.8]]
start: {x: 0.75, y: 0.75, heading_deg: 0.0}
goal: {x: 2.3, y: 4.125}
