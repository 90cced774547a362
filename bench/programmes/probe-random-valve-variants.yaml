# Randomly fluctuating rail with the valve x2 slower or faster than nominal (realism: the rig config describes
# the valve it has): the two hardest kinds of the programme together. Found in session 14: at 50 km/h 12 t
# with the slow valve `default` locks the wheel 0.21 s where the causal reference does not.
description: "fluctuating rail with valve variants (a probe of random rail × the valve variants, session 14)"
cells:
  - name: random 0.05-0.3 100km/h 16t seed1 valve-slow
    kind: random
    v0_kmh: 100
    axle_load_t: 16
    scenario: {mu0: 0.1, profiles: [{kind: random, from_m: 0.0, to_m: 150.0, mu0_min: 0.05, mu0_max: 0.3, segment_min_m: 1.0, segment_max_m: 5.0, seed: 1}]}
    realism: {valve_lag_factor: 2.0, valve_dead_time_factor: 2.0}
  - name: random 0.05-0.3 100km/h 16t seed1 valve-nominal
    kind: random
    v0_kmh: 100
    axle_load_t: 16
    scenario: {mu0: 0.1, profiles: [{kind: random, from_m: 0.0, to_m: 150.0, mu0_min: 0.05, mu0_max: 0.3, segment_min_m: 1.0, segment_max_m: 5.0, seed: 1}]}
  - name: random 0.05-0.3 100km/h 16t seed1 valve-fast
    kind: random
    v0_kmh: 100
    axle_load_t: 16
    scenario: {mu0: 0.1, profiles: [{kind: random, from_m: 0.0, to_m: 150.0, mu0_min: 0.05, mu0_max: 0.3, segment_min_m: 1.0, segment_max_m: 5.0, seed: 1}]}
    realism: {valve_lag_factor: 0.5, valve_dead_time_factor: 0.5}
  - name: random 0.05-0.3 50km/h 12t seed2 valve-slow
    kind: random
    v0_kmh: 50
    axle_load_t: 12
    scenario: {mu0: 0.1, profiles: [{kind: random, from_m: 0.0, to_m: 150.0, mu0_min: 0.05, mu0_max: 0.3, segment_min_m: 1.0, segment_max_m: 5.0, seed: 2}]}
    realism: {valve_lag_factor: 2.0, valve_dead_time_factor: 2.0}
  - name: random 0.05-0.3 150km/h 22.5t seed3 valve-slow
    kind: random
    v0_kmh: 150
    axle_load_t: 22.5
    scenario: {mu0: 0.1, profiles: [{kind: random, from_m: 0.0, to_m: 150.0, mu0_min: 0.05, mu0_max: 0.3, segment_min_m: 1.0, segment_max_m: 5.0, seed: 3}]}
    realism: {valve_lag_factor: 2.0, valve_dead_time_factor: 2.0}
