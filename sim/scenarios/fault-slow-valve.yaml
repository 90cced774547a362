# The valve becomes sluggish (dirty spool, low supply): lag and dead time x10 from brake application.
description: valve lag and dead time x10 from brake application
friction_law: fingberg
mu0: 0.4
faults:
  - {at_s: 0.0, kind: slow_valve, factor: 10.0}
