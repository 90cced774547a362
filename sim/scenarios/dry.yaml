# Dry rail: the paper's reference condition (Tables 3, 4, 6: mu0 = 0.4). The default scenario.
description: dry rail, mu0 0.4
friction_law: fingberg
mu0: 0.4
