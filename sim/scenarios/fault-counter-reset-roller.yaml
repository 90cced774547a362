# The roller encoder node reboots: silent for 50 ms, then its rolling counter, position count, timestamp
# and uptime restart from zero.
description: roller encoder reboots at 2 s (50 ms silent, counters from 0)
friction_law: fingberg
mu0: 0.4
faults:
  - {at_s: 2.0, kind: counter_reset, target: roller_encoder, duration_s: 0.05}
