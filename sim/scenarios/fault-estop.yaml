# The operator presses the e-stop 1.5 s after brake application (latched: it stays pressed). The safety
# circuit cuts the drive's torque (safe torque off) at once, as the rig's hardware does.
description: e-stop pressed at 1.5 s
friction_law: fingberg
mu0: 0.4
faults:
  - {at_s: 1.5, kind: estop}
