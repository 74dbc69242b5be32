name: coverage_rectangle
description: >-
  Mulch a 20 x 12 m rectangle: two headland rings, then swaths the long way (angle auto), turned by pivots
  (docs/coverage.md)
seed: 1
datum: {lat: 40.2033, lon: -8.4103}
start: {x: 2.0, y: 2.0, yaw_deg: 0.0}
area:
  boundary: [[0, 0], [20, 0], [20, 12], [0, 12]]
coverage: {headland_m: auto, angle_deg: auto, order: boustrophedon}
gnss:
  mode: rtk_fixed
controller: nonlinear
planner: astar
