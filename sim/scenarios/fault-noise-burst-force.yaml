# A burst of electrical noise on the strain-gauge amplifier: 200 N standard deviation for 0.3 s.
description: force beam noise burst (200 N rms) for 0.3 s at 1 s
friction_law: fingberg
mu0: 0.4
faults:
  - {at_s: 1.0, kind: noise_burst, target: force_beam, duration_s: 0.3, amplitude: 200.0}
