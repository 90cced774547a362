# Contaminated rail (paper Table 5: mu0 = 0.14; the text's 0.15 is a misprint, see NOTES.md).
description: contaminated rail (leaves, grease), mu0 0.14
friction_law: fingberg
mu0: 0.14
