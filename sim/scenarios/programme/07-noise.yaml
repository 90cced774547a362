# Sensor noise: encoders' interpolation noise, force beam and pressure sensor noise three times the defaults.
description: sensor noise x3
cells:
  - {name: noise3 mu0.2 100km/h 16t, kind: sensor_noise, v0_kmh: 100, axle_load_t: 16,
     scenario: {mu0: 0.2}, realism: {noise_factor: 3.0}, seed: 1}
  - name: noise3 patch 0.07 100km/h 16t
    kind: sensor_noise
    v0_kmh: 100
    axle_load_t: 16
    seed: 2
    scenario: {mu0: 0.4, adhesion: [{from_m: 5.0, to_m: 15.0, mu0: 0.07}]}
    realism: {noise_factor: 3.0}
  - {name: noise3 mu0.07 50km/h 12t, kind: sensor_noise, v0_kmh: 50, axle_load_t: 12,
     scenario: {mu0: 0.07}, realism: {noise_factor: 3.0}, seed: 3}
