name: forest_pass
description: >
  Three 40 m mulching passes 3.6 m apart (three tool widths), joined by 3.6 m legs the tracked machine
  pivots onto; ten trees of 0.3-0.5 m radius stand on and near the lines, and RTK drops to float for
  20 s halfway along the second pass.
# Why 3.6 m and not the tool's 1.2 m: the machine keeps 1.5 m + the tree's radius (+ up to a cell) from a
# tree, 2.0-2.3 m here, so at 1.2 m spacing every tree near one line also blocks both neighbours and each tree
# is scored three times (tried: 39 % coverage with the line cost, the block a maze); at three tool widths a
# tree's detour and keep-out stay on its own pass, and the connecting leg stays short. The passes
# in between are a second visit's work.
seed: 1
duration_limit_s: 420
datum: {lat: 40.2033, lon: -8.4103}
start: {x: -3.0, y: 0.0, yaw_deg: 0.0}
waypoints:
  - [0.0, 0.0]
  - [40.0, 0.0]
  - [40.0, 3.6]
  - [0.0, 3.6]
  - [0.0, 7.2]
  - [40.0, 7.2]
obstacles:
  # pass 1 (y = 0): on the line, 1.2 m south of it, 0.3 m north of it
  - {shape: circle, x: 8.0, y: 0.0, radius: 0.4}
  - {shape: circle, x: 19.0, y: -1.2, radius: 0.35}
  - {shape: circle, x: 30.0, y: 0.3, radius: 0.5}
  # pass 2 (y = 3.6): on the line, 1.2 m south, 0.3 m south
  - {shape: circle, x: 34.0, y: 3.6, radius: 0.3}
  - {shape: circle, x: 23.0, y: 2.4, radius: 0.45}
  - {shape: circle, x: 12.0, y: 3.3, radius: 0.35}
  # pass 3 (y = 7.2): 1.0 m north, on the line, 0.6 m south, 1.4 m north
  - {shape: circle, x: 5.0, y: 8.2, radius: 0.3}
  - {shape: circle, x: 16.0, y: 7.2, radius: 0.5}
  - {shape: circle, x: 27.0, y: 6.6, radius: 0.4}
  - {shape: circle, x: 37.0, y: 8.6, radius: 0.3}
gnss:
  mode: rtk_fixed
  events:
    - {t_s: 150, mode: rtk_float}
    - {t_s: 170, mode: rtk_fixed}
planner: astar
