# The wheel_encoder node stops sending (all its frames, heartbeat included) for 0.2 s, 2 s after brake application.
description: wheel_encoder stops sending for 0.2 s at 2 s
friction_law: fingberg
mu0: 0.4
faults:
  - {at_s: 2.0, kind: sensor_dropout, target: wheel_encoder, duration_s: 0.2}
