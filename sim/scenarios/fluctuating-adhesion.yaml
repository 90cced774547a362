# Randomly fluctuating rail (leaves, drizzle on a dirty rail): from brake application, 150 m of roller
# distance in segments of 1-5 m, each with mu0 drawn log-uniformly in 0.05-0.3 (seeded, so every run sees the
# same rail), then the scenario's mu0. The profile is expanded at load into adhesion changes: the log's
# config holds the concrete steps. The programme's 'random' cells are built the same way (docs/sim.md).
description: randomly fluctuating adhesion, mu0 0.05-0.3 in 1-5 m segments over 150 m
friction_law: fingberg
mu0: 0.2
profiles:
  - {kind: random, from_m: 0.0, to_m: 150.0, mu0_min: 0.05, mu0_max: 0.3, segment_min_m: 1.0, segment_max_m: 5.0,
     seed: 1}
