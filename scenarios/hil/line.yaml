name: line
description: One 40 m line east; the hardware-in-the-loop tests kill drive on it mid-leg
seed: 1
duration_limit_s: 200
datum: {lat: 40.2033, lon: -8.4103}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
waypoints: [[40, 0]]
