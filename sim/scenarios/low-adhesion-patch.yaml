# Dry rail with a low-adhesion patch (the issue's example): mu0 0.07 between 20 m and 45 m of roller
# distance since brake application, dry before and after.
description: low-adhesion patch, mu0 0.07 on 20-45 m
friction_law: fingberg
mu0: 0.4
adhesion:
  - {from_m: 20.0, to_m: 45.0, mu0: 0.07}
