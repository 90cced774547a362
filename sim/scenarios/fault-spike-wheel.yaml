# One wheel-encoder frame carries a count 500 counts off (an EMI spike on the count); the next is right.
description: single spike of +500 counts on the wheel encoder at 1 s
friction_law: fingberg
mu0: 0.4
faults:
  - {at_s: 1.0, kind: spike, target: wheel_encoder, amplitude: 500.0}
