# Wet rail (paper Table 5: mu0 = 0.2).
description: wet rail, mu0 0.2
friction_law: fingberg
mu0: 0.2
