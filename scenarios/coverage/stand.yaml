name: coverage_stand
description: >-
  Mulch an irregular stand of 1030 m2: a concave north side, two holes (a wet hollow and a protected
  regeneration patch, not to be worked) and 30 trees of 0.15-0.3 m radius (a fixed list), which the passes
  leave to the planner's avoidance while driving; the trees stand clear of where the plan turns in place,
  and 3.7 m or more apart, so that the machine (1.5 m of clearance from its centre) passes between any two
seed: 1
datum: {lat: 40.2033, lon: -8.4103}
start: {x: 1.0, y: 1.0, yaw_deg: 0.0}
area:
  boundary: [[0, 0], [46, -1.2], [47, 22], [29, 23], [24, 18], [19.5, 23], [0, 22]]
  holes:
    - [[4.5, 8], [8.5, 8], [8.5, 12], [4.5, 12]]
    - [[38, 6], [42, 5.4], [40.3, 10.4]]
coverage: {headland_m: auto, angle_deg: auto, order: boustrophedon}
obstacles:  # 30 trees: 2.4 m or more from the boundary, 2 m from the holes, 3.7 m from each other
  - {shape: circle, x: 25.3, y: 7.1, radius: 0.21}
  - {shape: circle, x: 31.7, y: 6.8, radius: 0.25}
  - {shape: circle, x: 5.7, y: 3.3, radius: 0.22}
  - {shape: circle, x: 17, y: 6.4, radius: 0.28}
  - {shape: circle, x: 32.6, y: 18.2, radius: 0.3}
  - {shape: circle, x: 19.7, y: 11.9, radius: 0.28}
  - {shape: circle, x: 29.7, y: 14.6, radius: 0.24}
  - {shape: circle, x: 14.7, y: 17.7, radius: 0.27}
  - {shape: circle, x: 23.1, y: 10.3, radius: 0.23}
  - {shape: circle, x: 9.5, y: 18.1, radius: 0.28}
  - {shape: circle, x: 32.8, y: 11.8, radius: 0.28}
  - {shape: circle, x: 30, y: 1.6, radius: 0.24}
  - {shape: circle, x: 12, y: 14.7, radius: 0.16}
  - {shape: circle, x: 14.5, y: 9.2, radius: 0.27}
  - {shape: circle, x: 16.3, y: 13.8, radius: 0.3}
  - {shape: circle, x: 37.2, y: 19, radius: 0.16}
  - {shape: circle, x: 19.1, y: 3, radius: 0.17}
  - {shape: circle, x: 5.7, y: 14.3, radius: 0.2}
  - {shape: circle, x: 40.9, y: 19.2, radius: 0.24}
  - {shape: circle, x: 18.7, y: 17, radius: 0.2}
  - {shape: circle, x: 38.4, y: 1.4, radius: 0.28}
  - {shape: circle, x: 36.4, y: 14.7, radius: 0.18}
  - {shape: circle, x: 24.1, y: 2.5, radius: 0.27}
  - {shape: circle, x: 14.5, y: 2.9, radius: 0.29}
  - {shape: circle, x: 21.4, y: 6.5, radius: 0.18}
  - {shape: circle, x: 28.1, y: 11, radius: 0.28}
  - {shape: circle, x: 22.9, y: 14.3, radius: 0.28}
  - {shape: circle, x: 10.7, y: 3.4, radius: 0.25}
  - {shape: circle, x: 2.4, y: 9.5, radius: 0.15}
  - {shape: circle, x: 5.2, y: 19.8, radius: 0.21}
gnss:
  mode: rtk_fixed
controller: nonlinear
planner: astar
