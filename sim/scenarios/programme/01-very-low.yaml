# EN 15595-style programme: very low adhesion (mu0 0.05-0.07) over the whole stop. Distances at rig scale.
description: very low adhesion, mu0 0.05-0.06, whole stop
cells:
  - {name: very-low mu0.05 50km/h 12t, kind: very_low, v0_kmh: 50, axle_load_t: 12, quick: true,
     scenario: {mu0: 0.05}}
  - {name: very-low mu0.06 100km/h 16t ramp0.3, kind: very_low, v0_kmh: 100, axle_load_t: 16, ramp_s: 0.3,
     scenario: {mu0: 0.06}}
  - {name: very-low mu0.05 150km/h 22.5t, kind: very_low, v0_kmh: 150, axle_load_t: 22.5,
     scenario: {mu0: 0.05}}
  - {name: very-low mu0.06 200km/h 12t, kind: very_low, v0_kmh: 200, axle_load_t: 12,
     scenario: {mu0: 0.06}}
