# A misbehaving device floods the bus with frames of IDs the DBC does not define: 2000 frames/s for 0.5 s.
description: unknown-ID flood (2000 frames/s) for 0.5 s at 1 s
friction_law: fingberg
mu0: 0.4
faults:
  - {at_s: 1.0, kind: unknown_id_flood, duration_s: 0.5, rate_hz: 2000.0}
