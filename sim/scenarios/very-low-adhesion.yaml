# Very low adhesion (paper Table 5: mu0 = 0.07): any 8 bar demand slides the wheel without anti-skid.
description: very low adhesion, mu0 0.07
friction_law: fingberg
mu0: 0.07
