description: >-
  Ten more seeds of randomly fluctuating rail (issue 12's fourteenth round): a change whose effect on random rail is
  chaotic (one slide more or less early in a stop shifts every later segment) is judged on these beside the twelve
  random cells of the programme and the other probes, never on one cell. Not the acceptance programme.
cells:
  - {name: probe random 0.05-0.3 100km/h 16t seed31, kind: random, v0_kmh: 100, axle_load_t: 16, scenario: {mu0: 0.2},
     profiles: [{kind: random, from_m: 0.0, to_m: 150.0, mu0_min: 0.05, mu0_max: 0.3, segment_min_m: 1.0, segment_max_m: 5.0, seed: 31}]}
  - {name: probe random 0.04-0.4 200km/h 22.5t seed32, kind: random, v0_kmh: 200, axle_load_t: 22.5, scenario: {mu0: 0.2},
     profiles: [{kind: random, from_m: 0.0, to_m: 500.0, mu0_min: 0.04, mu0_max: 0.4, segment_min_m: 2.0, segment_max_m: 10.0, seed: 32}]}
  - {name: probe random 0.05-0.4 50km/h 12t seed33, kind: random, v0_kmh: 50, axle_load_t: 12, scenario: {mu0: 0.2},
     profiles: [{kind: random, from_m: 0.0, to_m: 40.0, mu0_min: 0.05, mu0_max: 0.4, segment_min_m: 0.5, segment_max_m: 2.0, seed: 33}]}
  - {name: probe random 0.05-0.3 120km/h 12t seed34 ramp0.3, kind: random, v0_kmh: 120, axle_load_t: 12, ramp_s: 0.3,
     scenario: {mu0: 0.2},
     profiles: [{kind: random, from_m: 0.0, to_m: 150.0, mu0_min: 0.05, mu0_max: 0.3, segment_min_m: 1.0, segment_max_m: 6.0, seed: 34}]}
  - {name: probe random 0.04-0.3 200km/h 16t seed35, kind: random, v0_kmh: 200, axle_load_t: 16, scenario: {mu0: 0.2},
     profiles: [{kind: random, from_m: 0.0, to_m: 500.0, mu0_min: 0.04, mu0_max: 0.3, segment_min_m: 2.0, segment_max_m: 8.0, seed: 35}]}
  - {name: probe random 0.06-0.35 70km/h 22.5t seed36, kind: random, v0_kmh: 70, axle_load_t: 22.5, scenario: {mu0: 0.2},
     profiles: [{kind: random, from_m: 0.0, to_m: 100.0, mu0_min: 0.06, mu0_max: 0.35, segment_min_m: 0.7, segment_max_m: 3.0, seed: 36}]}
  - {name: probe random 0.05-0.35 150km/h 16t seed37, kind: random, v0_kmh: 150, axle_load_t: 16, scenario: {mu0: 0.2},
     profiles: [{kind: random, from_m: 0.0, to_m: 300.0, mu0_min: 0.05, mu0_max: 0.35, segment_min_m: 1.5, segment_max_m: 6.0, seed: 37}]}
  - {name: probe random 0.06-0.4 80km/h 20t seed38, kind: random, v0_kmh: 80, axle_load_t: 20, scenario: {mu0: 0.2},
     profiles: [{kind: random, from_m: 0.0, to_m: 100.0, mu0_min: 0.06, mu0_max: 0.4, segment_min_m: 1.0, segment_max_m: 4.0, seed: 38}]}
  - {name: probe random 0.05-0.3 160km/h 20t seed39, kind: random, v0_kmh: 160, axle_load_t: 20, scenario: {mu0: 0.2},
     profiles: [{kind: random, from_m: 0.0, to_m: 350.0, mu0_min: 0.05, mu0_max: 0.3, segment_min_m: 2.0, segment_max_m: 8.0, seed: 39}]}
  - {name: probe random 0.04-0.35 110km/h 14t seed40 ramp0.3, kind: random, v0_kmh: 110, axle_load_t: 14, ramp_s: 0.3,
     scenario: {mu0: 0.2},
     profiles: [{kind: random, from_m: 0.0, to_m: 150.0, mu0_min: 0.04, mu0_max: 0.35, segment_min_m: 1.0, segment_max_m: 5.0, seed: 40}]}
