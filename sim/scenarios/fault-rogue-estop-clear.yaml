# A rogue node on SAFETY_ESTOP reports "no e-stop" beside the real chain from 0.5 s after brake application:
# the interleaved counters of two senders are a counter fault on the safety node.
description: rogue sender on SAFETY_ESTOP hiding the e-stop, 0.5 s into the brake
friction_law: fingberg
mu0: 0.4
faults:
  - {at_s: 0.5, kind: rogue_estop_clear}
