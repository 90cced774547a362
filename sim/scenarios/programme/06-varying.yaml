# Slowly varying adhesion (a staircase of 0.5 m steps) and randomly fluctuating adhesion (seeded: segments of
# random length, mu0 log-uniform in a band). The oracle follows the peak of every step.
description: slowly varying and randomly fluctuating adhesion
cells:
  - name: slow 0.4-0.07 100km/h 16t
    kind: slow_varying
    v0_kmh: 100
    axle_load_t: 16
    scenario: {mu0: 0.07}
    profiles: [{kind: ramp, from_m: 0.0, to_m: 40.0, mu0_from: 0.4, mu0_to: 0.07, step_m: 0.5}]
  - name: slow 0.07-0.3 150km/h 16t
    kind: slow_varying
    v0_kmh: 150
    axle_load_t: 16
    scenario: {mu0: 0.3}
    profiles: [{kind: ramp, from_m: 0.0, to_m: 80.0, mu0_from: 0.07, mu0_to: 0.3, step_m: 0.5}]
  - name: random 0.05-0.3 100km/h 16t seed1
    kind: random
    v0_kmh: 100
    axle_load_t: 16
    scenario: {mu0: 0.2}
    profiles: [{kind: random, from_m: 0.0, to_m: 150.0, mu0_min: 0.05, mu0_max: 0.3, segment_min_m: 1.0,
                segment_max_m: 5.0, seed: 1}]
  - name: random 0.04-0.4 200km/h 22.5t seed2
    kind: random
    v0_kmh: 200
    axle_load_t: 22.5
    scenario: {mu0: 0.2}
    profiles: [{kind: random, from_m: 0.0, to_m: 500.0, mu0_min: 0.04, mu0_max: 0.4, segment_min_m: 2.0,
                segment_max_m: 10.0, seed: 2}]
  - name: random 0.05-0.4 50km/h 12t seed3 ramp0.3
    kind: random
    v0_kmh: 50
    axle_load_t: 12
    ramp_s: 0.3
    scenario: {mu0: 0.2}
    profiles: [{kind: random, from_m: 0.0, to_m: 40.0, mu0_min: 0.05, mu0_max: 0.4, segment_min_m: 0.5,
                segment_max_m: 2.0, seed: 3}]
