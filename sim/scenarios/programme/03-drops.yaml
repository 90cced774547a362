# High -> low adhesion drops at several points of the stop (rig-scale roller distance since brake application).
# Dry 100 km/h 16 t stops in ~32 m at the ideal, 200 km/h 12 t in ~104 m, 50 km/h 22.5 t in ~12 m.
description: high to low adhesion at 10 %, 50 % and 85 % of the dry stop
cells:
  - {name: drop-early 0.4-0.07 100km/h 16t, kind: drop, v0_kmh: 100, axle_load_t: 16,
     scenario: {mu0: 0.4, adhesion: [{from_m: 3.0, to_m: null, mu0: 0.07}]}}
  - {name: drop-mid 0.4-0.05 100km/h 16t, kind: drop, v0_kmh: 100, axle_load_t: 16, quick: true,
     scenario: {mu0: 0.4, adhesion: [{from_m: 16.0, to_m: null, mu0: 0.05}]}}
  - {name: drop-late 0.4-0.07 200km/h 12t, kind: drop, v0_kmh: 200, axle_load_t: 12,
     scenario: {mu0: 0.4, adhesion: [{from_m: 88.0, to_m: null, mu0: 0.07}]}}
  - {name: drop-mid 0.2-0.05 150km/h 22.5t ramp0.3, kind: drop, v0_kmh: 150, axle_load_t: 22.5, ramp_s: 0.3,
     scenario: {mu0: 0.2, adhesion: [{from_m: 50.0, to_m: null, mu0: 0.05}]}}
  - {name: drop-mid 0.4-0.1 50km/h 22.5t, kind: drop, v0_kmh: 50, axle_load_t: 22.5,
     scenario: {mu0: 0.4, adhesion: [{from_m: 6.0, to_m: null, mu0: 0.1}]}}
