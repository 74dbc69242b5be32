name: goal_in_obstacle_next
description: >
  The second of three waypoints lies inside a boulder and the third lies beyond it: the machine stops short of
  the boulder where it can still turn, counts the goal there, and the third line starts where it stands and goes
  round the boulder
seed: 1
duration_limit_s: 200
datum: {lat: 40.2033, lon: -8.4103}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
waypoints:
  - [15, 0]
  - [15, 12]
  - [15, 24]
obstacles:
  - {shape: circle, x: 15.0, y: 12.0, radius: 1.2}
planner: astar
