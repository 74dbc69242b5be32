name: garbage_obstacles
description: >
  One 40 m line east; the LiDAR box stream sends noise for 3 s mid-leg (a wrong baud rate, a damaged
  cable): the machine stops for stale obstacles within the timeout and drives on once messages return
seed: 1
duration_limit_s: 200
datum: {lat: 40.2033, lon: -8.4103}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
waypoints: [[40, 0]]
faults:
  garbage:
    - {stream: obstacles, t_s: 20, duration_s: 3}
