description: >-
  More seeds of the two kinds whose outcome is chaotic (randomly fluctuating rail, repeated patches) and deep
  repeated patches: a probe for generalisation, not the acceptance programme. One slide more or less early in a
  stop on such rail shifts every later segment, so a change is judged on these many cells, not on the
  programme's three random ones (docs/antiskid.md, eleventh and twelfth rounds, where the first twelve were
  defined; written out here with the to_m their text leaves open, and benched anew).
cells:
  - {name: probe random 0.05-0.3 100km/h 16t seed4, kind: random, v0_kmh: 100, axle_load_t: 16, scenario: {mu0: 0.2},
     profiles: [{kind: random, from_m: 0.0, to_m: 150.0, mu0_min: 0.05, mu0_max: 0.3, segment_min_m: 1.0, segment_max_m: 5.0, seed: 4}]}
  - {name: probe random 0.04-0.4 200km/h 22.5t seed5, kind: random, v0_kmh: 200, axle_load_t: 22.5, scenario: {mu0: 0.2},
     profiles: [{kind: random, from_m: 0.0, to_m: 500.0, mu0_min: 0.04, mu0_max: 0.4, segment_min_m: 2.0, segment_max_m: 10.0, seed: 5}]}
  - {name: probe random 0.05-0.4 50km/h 12t seed6, kind: random, v0_kmh: 50, axle_load_t: 12, scenario: {mu0: 0.2},
     profiles: [{kind: random, from_m: 0.0, to_m: 40.0, mu0_min: 0.05, mu0_max: 0.4, segment_min_m: 0.5, segment_max_m: 2.0, seed: 6}]}
  - {name: probe random 0.05-0.3 120km/h 12t seed8 ramp0.3, kind: random, v0_kmh: 120, axle_load_t: 12, ramp_s: 0.3,
     scenario: {mu0: 0.2},
     profiles: [{kind: random, from_m: 0.0, to_m: 150.0, mu0_min: 0.05, mu0_max: 0.3, segment_min_m: 1.0, segment_max_m: 6.0, seed: 8}]}
  - {name: probe random 0.04-0.3 200km/h 16t seed9, kind: random, v0_kmh: 200, axle_load_t: 16, scenario: {mu0: 0.2},
     profiles: [{kind: random, from_m: 0.0, to_m: 500.0, mu0_min: 0.04, mu0_max: 0.3, segment_min_m: 2.0, segment_max_m: 8.0, seed: 9}]}
  - {name: probe random 0.06-0.35 70km/h 22.5t seed10, kind: random, v0_kmh: 70, axle_load_t: 22.5, scenario: {mu0: 0.2},
     profiles: [{kind: random, from_m: 0.0, to_m: 100.0, mu0_min: 0.06, mu0_max: 0.35, segment_min_m: 0.7, segment_max_m: 3.0, seed: 10}]}
  - {name: probe repeated 0.05x3m/10m 100km/h 16t, kind: repeated_patches, v0_kmh: 100, axle_load_t: 16, scenario: {mu0: 0.35},
     profiles: [{kind: repeat, from_m: 3.0, to_m: 60.0, mu0: 0.05, length_m: 3.0, period_m: 10.0}]}
  - {name: probe repeated 0.06x2m/7m 150km/h 12t, kind: repeated_patches, v0_kmh: 150, axle_load_t: 12, scenario: {mu0: 0.4},
     profiles: [{kind: repeat, from_m: 4.0, to_m: 120.0, mu0: 0.06, length_m: 2.0, period_m: 7.0}]}
  - {name: probe repeated 0.08x3m/8m 80km/h 20t ramp0.3, kind: repeated_patches, v0_kmh: 80, axle_load_t: 20, ramp_s: 0.3,
     scenario: {mu0: 0.3}, profiles: [{kind: repeat, from_m: 2.0, to_m: 50.0, mu0: 0.08, length_m: 3.0, period_m: 8.0}]}
  - {name: probe repeated 0.05x4m/12m 200km/h 22.5t, kind: repeated_patches, v0_kmh: 200, axle_load_t: 22.5, scenario: {mu0: 0.4},
     profiles: [{kind: repeat, from_m: 5.0, to_m: 200.0, mu0: 0.05, length_m: 4.0, period_m: 12.0}]}
  - {name: probe patchy 0.03x2m/8m 200km/h 16t, kind: repeated_patches, v0_kmh: 200, axle_load_t: 16, scenario: {mu0: 0.4},
     profiles: [{kind: repeat, from_m: 2.0, to_m: 400.0, mu0: 0.03, length_m: 2.0, period_m: 8.0}]}
  - {name: probe patchy 0.03x2m/8m 100km/h 12t, kind: repeated_patches, v0_kmh: 100, axle_load_t: 12, scenario: {mu0: 0.4},
     profiles: [{kind: repeat, from_m: 2.0, to_m: 400.0, mu0: 0.03, length_m: 2.0, period_m: 8.0}]}
  - {name: probe repeated-then-random 90km/h 14t seed21, kind: random, v0_kmh: 90, axle_load_t: 14,
     scenario: {mu0: 0.25, profiles: [{kind: repeat, from_m: 5, to_m: 30, mu0: 0.06, length_m: 1.5, period_m: 6}]},
     profiles: [{kind: random, from_m: 30.0, to_m: 90.0, mu0_min: 0.06, mu0_max: 0.3, segment_min_m: 1.0, segment_max_m: 4.0, seed: 21}]}
