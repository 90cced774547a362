# Dry rail that turns to very low adhesion mid-brake and stays there: 0.4 -> 0.07 from 15 m of roller
# distance since brake application (about mid-way of a 100 km/h dry stop at rig scale).
description: sudden drop of adhesion mid-brake, mu0 0.4 -> 0.07 at 15 m
friction_law: fingberg
mu0: 0.4
adhesion:
  - {from_m: 15.0, to_m: null, mu0: 0.07}
