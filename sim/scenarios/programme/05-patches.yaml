# Repeated low-adhesion patches (many per stop) and short patches (2 m or less at rig scale): each slide on a
# patch must not teach the controller a lower peak for the dry rail after it.
description: repeated patches and short patches on dry or wet rail
cells:
  - name: repeated 0.07x2m/5m 100km/h 16t
    kind: repeated_patches
    v0_kmh: 100
    axle_load_t: 16
    quick: true
    scenario: {mu0: 0.4}
    profiles: [{kind: repeat, from_m: 3.0, to_m: 40.0, mu0: 0.07, length_m: 2.0, period_m: 5.0}]
  - name: repeated 0.1x4m/12m 200km/h 12t
    kind: repeated_patches
    v0_kmh: 200
    axle_load_t: 12
    scenario: {mu0: 0.4}
    profiles: [{kind: repeat, from_m: 5.0, to_m: 140.0, mu0: 0.1, length_m: 4.0, period_m: 12.0}]
  - name: repeated 0.05x3m/10m 150km/h 22.5t ramp0.3
    kind: repeated_patches
    v0_kmh: 150
    axle_load_t: 22.5
    ramp_s: 0.3
    scenario: {mu0: 0.3}
    profiles: [{kind: repeat, from_m: 4.0, to_m: 150.0, mu0: 0.05, length_m: 3.0, period_m: 10.0}]
  - {name: short 0.05x1m 100km/h 16t, kind: short_patch, v0_kmh: 100, axle_load_t: 16,
     scenario: {mu0: 0.4, adhesion: [{from_m: 8.0, to_m: 9.0, mu0: 0.05}]}}
  - {name: short 0.03x2m 200km/h 16t, kind: short_patch, v0_kmh: 200, axle_load_t: 16,
     scenario: {mu0: 0.4, adhesion: [{from_m: 20.0, to_m: 22.0, mu0: 0.03}]}}
  - name: short 0.05x0.5m x4 50km/h 12t
    kind: short_patch
    v0_kmh: 50
    axle_load_t: 12
    scenario: {mu0: 0.3}
    profiles: [{kind: repeat, from_m: 1.0, to_m: 9.0, mu0: 0.05, length_m: 0.5, period_m: 2.0}]
