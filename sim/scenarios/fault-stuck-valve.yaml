# The proportional valve sticks: the caliper pressure stays where it was 0.5 s after brake application,
# whatever is commanded, until the end of the run.
description: valve stuck at its pressure 0.5 s after brake application
friction_law: fingberg
mu0: 0.4
faults:
  - {at_s: 0.5, kind: stuck_valve}
