# The force-beam amplifier's reading freezes (frames and counter keep coming).
description: force beam reading frozen from 1.5 s
friction_law: fingberg
mu0: 0.4
faults:
  - {at_s: 1.5, kind: frozen_value, target: force_beam, duration_s: 0.5}
