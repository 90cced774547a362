"""The bottom layer: what every other part of rigctl may import, and which imports nothing of rigctl's.

``errors`` (the error hierarchy), ``yamlio`` (strict config models, YAML loading with named errors),
``outcome`` (exit codes), ``paths`` (where the shipped data lives), ``clock`` (injected time), ``state``
(the estimator's output that controllers read), ``trips`` (why a run went to the safe state).
"""
