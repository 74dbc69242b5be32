name: silent_people
description: >
  One 40 m line east; the person detector goes silent mid-leg for 3 s (its connection stays up):
  the machine stops within the person timeout and drives on once detections come back
seed: 1
duration_limit_s: 200
datum: {lat: 40.2033, lon: -8.4103}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
waypoints: [[40, 0]]
faults:
  silent:
    - {sensor: people, t_s: 20, duration_s: 3}
