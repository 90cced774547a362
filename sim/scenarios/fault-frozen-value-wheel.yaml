# The wheel encoder keeps sending with a rolling counter but its count stops changing (a stuck sensor):
# to rigctl it looks like a locked wheel while the roller still turns.
description: wheel encoder count frozen from 1.5 s
friction_law: fingberg
mu0: 0.4
faults:
  - {at_s: 1.5, kind: frozen_value, target: wheel_encoder, duration_s: 0.5}
