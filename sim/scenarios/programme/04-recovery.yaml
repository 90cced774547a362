# Low -> high adhesion (the rail dries or the contaminant ends) and partial recovery (high -> very low ->
# medium): the controller must find the higher peak again and not keep braking at the low one.
description: recovery of adhesion, full and partial
cells:
  - {name: recovery 0.07-0.4 100km/h 16t, kind: recovery, v0_kmh: 100, axle_load_t: 16,
     scenario: {mu0: 0.07, adhesion: [{from_m: 30.0, to_m: null, mu0: 0.4}]}}
  - {name: recovery 0.05-0.3 150km/h 12t, kind: recovery, v0_kmh: 150, axle_load_t: 12,
     scenario: {mu0: 0.05, adhesion: [{from_m: 60.0, to_m: null, mu0: 0.3}]}}
  - {name: recovery 0.1-0.4 50km/h 22.5t ramp0.3, kind: recovery, v0_kmh: 50, axle_load_t: 22.5, ramp_s: 0.3,
     scenario: {mu0: 0.1, adhesion: [{from_m: 8.0, to_m: null, mu0: 0.4}]}}
  - {name: partial 0.4-0.07-0.2 100km/h 16t, kind: partial_recovery, v0_kmh: 100, axle_load_t: 16,
     scenario: {mu0: 0.4, adhesion: [{from_m: 5.0, to_m: 20.0, mu0: 0.07}, {from_m: 20.0, to_m: null, mu0: 0.2}]}}
  - {name: partial 0.3-0.05-0.14 200km/h 22.5t, kind: partial_recovery, v0_kmh: 200, axle_load_t: 22.5,
     scenario: {mu0: 0.3, adhesion: [{from_m: 30.0, to_m: 90.0, mu0: 0.05}, {from_m: 90.0, to_m: null, mu0: 0.14}]}}
