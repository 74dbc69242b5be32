name: gnss_loss
description: >
  One 40 m line east; the receiver's stream closes mid-leg for 3 s (a cable or the receiver's TCP
  server): the machine stops within the GNSS timeout, and drives on to the end once the stream is back
seed: 1
duration_limit_s: 200
datum: {lat: 40.2033, lon: -8.4103}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
waypoints: [[40, 0]]
faults:
  stream_loss:
    - {stream: receiver, t_s: 20, duration_s: 3}
