"""rigctl: control software of the 1:5 scale braking roller rig.

Layout, bottom to top (one job per subpackage, ros2_control seams; a lower layer never imports a higher one,
``tests/test_layers.py`` holds the order; the picture and "where do I put a new …" are in docs/architecture.md):
  base/      errors, units, YAML helpers, paths to the shipped data, the rig state type: imports no rigctl
  model/     physics only (numpy/scipy), no CAN, no I/O
  can/       bus factory, bus-fault detection, DBC loading, the frame codec, frame validation
  drivers/   one class per rig device, frames <-> SI values            } side by side,
  sim/       the simulated plant: nodes on the bus, scenarios, faults   } none imports
  antiskid/  anti-skid controllers behind one interface (no bus)        } the others
  runlog/    MCAP writer, schemas, Rerun live view, log reader
  analysis/  report, compare, friction-law identification, plots
  config.py  the assembled rig config (each part's own section)
  control/   the manager and its loop: estimator, watchdogs, interlocks, safe state, manoeuvre phases
  campaign/  the anti-skid bench and programme, oracle and causal reference, the fault campaign
  cli/       one module per subcommand; testing/: the pytest API for a team's own CI (``rigctl.testing``)
"""

__version__ = "0.1.0"
