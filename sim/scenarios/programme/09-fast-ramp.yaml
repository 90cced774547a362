# The fast demand ramp: 8 bar in 0.3 s. The first application must stop near the peak the valve is heading
# for, not overshoot it (7 bar applied against 6.1 needed slid on the old knee test).
description: 0.3 s demand ramp
cells:
  - {name: ramp0.3 mu0.4 100km/h 12t, kind: fast_ramp, v0_kmh: 100, axle_load_t: 12, ramp_s: 0.3, quick: true,
     scenario: {mu0: 0.4}}
  - {name: ramp0.3 mu0.2 150km/h 22.5t, kind: fast_ramp, v0_kmh: 150, axle_load_t: 22.5, ramp_s: 0.3,
     scenario: {mu0: 0.2}}
  - {name: ramp0.3 mu0.07 100km/h 16t, kind: fast_ramp, v0_kmh: 100, axle_load_t: 16, ramp_s: 0.3,
     scenario: {mu0: 0.07}}
  - {name: ramp0.3 mu0.4 200km/h 12t, kind: fast_ramp, v0_kmh: 200, axle_load_t: 12, ramp_s: 0.3,
     scenario: {mu0: 0.4}}
  - name: ramp0.3 patch 0.07 200km/h 16t
    kind: fast_ramp
    v0_kmh: 200
    axle_load_t: 16
    ramp_s: 0.3
    scenario: {mu0: 0.4, adhesion: [{from_m: 17.0, to_m: 52.0, mu0: 0.07}]}
