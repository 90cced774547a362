"""The control loop, the state estimator, watchdogs and interlocks, and the manoeuvre phases."""
