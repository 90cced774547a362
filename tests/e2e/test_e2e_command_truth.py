"""One command truth: the watchdog, the estimator and the log see the valve set-point that went on the bus.

Regression of a false trip: with ``can.valve_rate_limit_bar_per_s: 3`` the driver slews a 4 bar brake over
about 1.3 s, while the loop used to tell the valve-tracking watchdog it had commanded 4 bar at once: the
measured pressure lagged that "command" by more than the tracking limit and the run tripped "valve not
tracking" although the valve did exactly what it was sent.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from rigctl.config import RigConfig
from rigctl.control.manoeuvre import Manoeuvre
from rigctl.control.runner import RunResult


def test_rate_limited_valve_brakes_to_4_bar_without_a_false_trip(
    run_lockstep: Callable[..., RunResult], manoeuvre: Callable[..., Manoeuvre], rig: RigConfig
) -> None:
    limited = rig.model_copy(update={"can": rig.can.model_copy(update={"valve_rate_limit_bar_per_s": 3.0})})
    m = manoeuvre(v0_kmh=50, brake={"pressure_bar": 4.0, "ramp_s": 0.0}, antiskid={"enabled": False})
    res = run_lockstep(m, "dry", rig=limited)
    s = res.summary
    assert s["result"] == "ok" and s["exit_code"] == 0, s["cause"]
    cols = {k: np.asarray(v) for k, v in res.loop.columns.items()}
    brake = cols["phase"] == "brake"
    cmd = cols["pressure_cmd_bar"][brake]
    # what the log calls the command is what was framed: slewed at 3 bar/s (1 ms cycles), not a 4 bar step
    assert cmd.max() == 4.0
    steps = np.diff(cmd[cmd > 0.0])
    assert steps.max() <= 3.0 * 1e-3 + 1e-9


def test_an_ideal_valve_in_the_rig_config_brakes_with_anti_skid(
    run_lockstep: Callable[..., RunResult], manoeuvre: Callable[..., Manoeuvre], rig: RigConfig
) -> None:
    """``plant.valve.time_constant_s: 0`` (an ideal valve, a valid config) reached the controller's valve
    model as a division by zero: the run stopped with "anti-skid controller 'default' failed"."""
    valve = rig.plant.valve.model_copy(update={"time_constant_s": 0.0})
    ideal = rig.model_copy(update={"plant": rig.plant.model_copy(update={"valve": valve})})
    s = run_lockstep(manoeuvre(v0_kmh=50), "wet", rig=ideal).summary
    assert s["result"] == "ok" and s["exit_code"] == 0, s["cause"]
