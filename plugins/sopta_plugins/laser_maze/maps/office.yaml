# An office floor, 14 m x 9 m: a 2 m corridor (y = 3.5..5.5) with three rooms to the north and
# two to the south behind 0.15 m walls with 1 m doors, a table in the middle north room and a
# pillar in the south-east room. Walls are obstacles subtracted from the outer boundary (they
# may touch it). The robot starts at the west end of the corridor; the goal is in the
# south-east room, through the door at x = 9..10.
# Units: metres; headings in degrees, 0 = east (+x), counter-clockwise.
name: office
description: "An office floor, 14 m x 9 m: corridor, five rooms with 1 m doors, a table and a pillar"
boundary:
  - [0, 0]
  - [14, 0]
  - [14, 9]
  - [0, 9]
obstacles:
  # corridor north wall, doors at x = 2..3, 7..8, 11.5..12.5
  - [[0, 5.5], [2, 5.5], [2, 5.65], [0, 5.65]]
  - [[3, 5.5], [7, 5.5], [7, 5.65], [3, 5.65]]
  - [[8, 5.5], [11.5, 5.5], [11.5, 5.65], [8, 5.65]]
  - [[12.5, 5.5], [14, 5.5], [14, 5.65], [12.5, 5.65]]
  # corridor south wall, doors at x = 3..4, 9..10
  - [[0, 3.35], [3, 3.35], [3, 3.5], [0, 3.5]]
  - [[4, 3.35], [9, 3.35], [9, 3.5], [4, 3.5]]
  - [[10, 3.35], [14, 3.35], [14, 3.5], [10, 3.5]]
  # walls between the north rooms
  - [[4.5, 5.65], [4.65, 5.65], [4.65, 9], [4.5, 9]]
  - [[9.5, 5.65], [9.65, 5.65], [9.65, 9], [9.5, 9]]
  # wall between the south rooms
  - [[6.5, 0], [6.65, 0], [6.65, 3.35], [6.5, 3.35]]
  # a table in the middle north room and a pillar in the south-east room
  - [[6, 7], [8, 7], [8, 8], [6, 8]]
  - [[10.5, 1.2], [11.1, 1.2], [11.1, 1.8], [10.5, 1.8]]
start: {x: 0.8, y: 4.5, heading_deg: 0.0}
goal: {x: 12.5, y: 1.0}
