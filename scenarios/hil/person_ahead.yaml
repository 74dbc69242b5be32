name: person_ahead
description: >
  One 40 m line east with a person standing on it at 20 m until t = 45 s, who then walks off to the
  north: the machine must stop short of them and drive on once they have gone. Standing still, the
  person is met whenever the machine starts, so a slow start-up over the real interfaces cannot make
  the encounter miss (a crossing at a fixed time could).
seed: 1
duration_limit_s: 300
datum: {lat: 40.2033, lon: -8.4103}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
waypoints: [[40, 0]]
people:
  - {path: [[20, 0], [20, 25]], speed_mps: 0.6, loop: false, start_s: 45}
