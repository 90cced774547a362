# Extremely low adhesion: the optimum brake torque is below what 1 bar (4.7 Nm) gives, so the valve can only
# make it by pulsing between vent and 1 bar (pulse-density modulation).
description: extremely low adhesion (optimum below 1 bar)
cells:
  - {name: extremely-low mu0.03 50km/h 16t, kind: extremely_low, v0_kmh: 50, axle_load_t: 16,
     scenario: {mu0: 0.03}}
  - {name: extremely-low mu0.025 100km/h 12t, kind: extremely_low, v0_kmh: 100, axle_load_t: 12,
     scenario: {mu0: 0.025}}
  - {name: extremely-low mu0.025 50km/h 22.5t ramp0.3, kind: extremely_low, v0_kmh: 50, axle_load_t: 22.5,
     ramp_s: 0.3, scenario: {mu0: 0.025}}
