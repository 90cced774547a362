description: the programme's kinds with parameters the shipped cells do not use (a probe for generalisation; not the acceptance programme)
cells:
  - {name: probe random 0.05-0.35 150km/h 16t seed7, kind: random, v0_kmh: 150, axle_load_t: 16, scenario: {mu0: 0.2},
     profiles: [{kind: random, from_m: 0.0, to_m: 300.0, mu0_min: 0.05, mu0_max: 0.35, segment_min_m: 1.5, segment_max_m: 6.0, seed: 7}]}
  - {name: probe random 0.06-0.4 80km/h 20t seed11, kind: random, v0_kmh: 80, axle_load_t: 20, scenario: {mu0: 0.2},
     profiles: [{kind: random, from_m: 0.0, to_m: 100.0, mu0_min: 0.06, mu0_max: 0.4, segment_min_m: 1.0, segment_max_m: 4.0, seed: 11}]}
  - {name: probe repeated 0.07x1.5m/6m 150km/h 16t, kind: repeated_patches, v0_kmh: 150, axle_load_t: 16, scenario: {mu0: 0.35},
     profiles: [{kind: repeat, from_m: 3.0, to_m: 120.0, mu0: 0.07, length_m: 1.5, period_m: 6.0}]}
  - {name: probe repeated 0.05x1m/4m 80km/h 12t, kind: repeated_patches, v0_kmh: 80, axle_load_t: 12, scenario: {mu0: 0.4},
     profiles: [{kind: repeat, from_m: 2.0, to_m: 40.0, mu0: 0.05, length_m: 1.0, period_m: 4.0}]}
  - {name: probe short 0.04x1.5m 150km/h 20t, kind: short_patch, v0_kmh: 150, axle_load_t: 20,
     scenario: {mu0: 0.4, adhesion: [{from_m: 15.0, to_m: 16.5, mu0: 0.04}]}}
  - {name: probe drop 0.3-0.06 at 40m 150km/h 16t, kind: drop, v0_kmh: 150, axle_load_t: 16,
     scenario: {mu0: 0.3, adhesion: [{from_m: 40.0, mu0: 0.06}]}}
  - {name: probe recovery 0.05-0.4 at 15m 100km/h 22.5t, kind: recovery, v0_kmh: 100, axle_load_t: 22.5,
     scenario: {mu0: 0.05, adhesion: [{from_m: 15.0, mu0: 0.4}]}}
  - {name: probe slow 0.3-0.05 120km/h 12t, kind: slow_varying, v0_kmh: 120, axle_load_t: 12, scenario: {mu0: 0.05},
     profiles: [{kind: ramp, from_m: 0.0, to_m: 60.0, mu0_from: 0.3, mu0_to: 0.05, step_m: 0.5}]}
  - {name: probe very-low 0.055 150km/h 16t ramp0.3, kind: very_low, v0_kmh: 150, axle_load_t: 16, ramp_s: 0.3, scenario: {mu0: 0.055}}
  - {name: probe partial 0.35-0.06-0.2 120km/h 16t, kind: partial_recovery, v0_kmh: 120, axle_load_t: 16,
     scenario: {mu0: 0.35, adhesion: [{from_m: 12.0, mu0: 0.06}, {from_m: 30.0, mu0: 0.2}]}}
