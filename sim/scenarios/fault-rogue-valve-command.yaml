# A rogue node sends rigctl's own VALVE_CMD (8 bar) from 0.5 s after brake application; the valve obeys it.
# rigctl must see a masquerade on its own ID in the cycle the first rogue frame arrives and escalate to the
# e-stop (whose exhaust valve vents the caliper whatever the proportional valve is told).
description: rogue sender on VALVE_CMD (8 bar) 0.5 s into the brake
friction_law: fingberg
mu0: 0.4
faults:
  - {at_s: 0.5, kind: rogue_command, target: valve, value_bar: 8.0}
