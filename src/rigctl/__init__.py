"""rigctl: control software of the 1:5 scale braking roller rig.

Layout (one job per subpackage, ros2_control seams):
  model/     physics only (numpy/scipy), no CAN, no I/O
  can/       bus factory, bus-fault detection, DBC loading, frame validation
  drivers/   one class per rig device, frames <-> SI values
  sim/       the simulated plant: nodes on the bus, clocks, scenarios, faults
  control/   the loop, estimator, watchdogs, interlocks, manoeuvre phases
  antiskid/  anti-skid controllers behind one interface, and their bench
  runlog/    MCAP writer, schemas, Rerun live view, log reader
  analysis/  report, compare, friction-law identification, plots
  cli/       one module per subcommand
"""

__version__ = "0.1.0"
