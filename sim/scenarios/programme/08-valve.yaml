# Valve variants: the plant's valve lag and dead time x0.5 (25 ms, 7.5 ms) and x2 (100 ms, 30 ms) while the
# controller keeps the rig config's nominal values. Both demand ramps.
description: valve 2x faster and 2x slower than nominal
cells:
  - name: valve-fast patch 0.07 100km/h 16t
    kind: valve_variant
    v0_kmh: 100
    axle_load_t: 16
    scenario: {mu0: 0.4, adhesion: [{from_m: 5.0, to_m: 15.0, mu0: 0.07}]}
    realism: {valve_lag_factor: 0.5, valve_dead_time_factor: 0.5}
  - name: valve-slow patch 0.07 100km/h 16t
    kind: valve_variant
    v0_kmh: 100
    axle_load_t: 16
    quick: true
    scenario: {mu0: 0.4, adhesion: [{from_m: 5.0, to_m: 15.0, mu0: 0.07}]}
    realism: {valve_lag_factor: 2.0, valve_dead_time_factor: 2.0}
  - {name: valve-fast mu0.14 100km/h 12t ramp0.3, kind: valve_variant, v0_kmh: 100, axle_load_t: 12, ramp_s: 0.3,
     scenario: {mu0: 0.14}, realism: {valve_lag_factor: 0.5, valve_dead_time_factor: 0.5}}
  - {name: valve-slow mu0.14 100km/h 12t ramp0.3, kind: valve_variant, v0_kmh: 100, axle_load_t: 12, ramp_s: 0.3,
     scenario: {mu0: 0.14}, realism: {valve_lag_factor: 2.0, valve_dead_time_factor: 2.0}}
  - {name: valve-fast mu0.4 50km/h 12t, kind: valve_variant, v0_kmh: 50, axle_load_t: 12,
     scenario: {mu0: 0.4}, realism: {valve_lag_factor: 0.5, valve_dead_time_factor: 0.5}}
  - {name: valve-slow mu0.4 50km/h 12t, kind: valve_variant, v0_kmh: 50, axle_load_t: 12,
     scenario: {mu0: 0.4}, realism: {valve_lag_factor: 2.0, valve_dead_time_factor: 2.0}}
  - name: valve-slow drop 0.4-0.07 200km/h 16t
    kind: valve_variant
    v0_kmh: 200
    axle_load_t: 16
    scenario: {mu0: 0.4, adhesion: [{from_m: 35.0, to_m: null, mu0: 0.07}]}
    realism: {valve_lag_factor: 2.0, valve_dead_time_factor: 2.0}
  - name: valve-fast extremely-low mu0.03 50km/h 16t
    kind: valve_variant
    v0_kmh: 50
    axle_load_t: 16
    scenario: {mu0: 0.03}
    realism: {valve_lag_factor: 0.5, valve_dead_time_factor: 0.5}
