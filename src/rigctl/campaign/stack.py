"""Bench cells on the full stack: the manoeuvre runner in lockstep on the simulated plant (virtual bus).

Each cell becomes a manoeuvre (V0, axle load, 8 bar by a 1 s ramp, the controller under test) and a
scenario (friction law, μ0, the adhesion changes along the distance), run by
:func:`rigctl.control.runner.run_manoeuvre` exactly as ``rigctl run --clock lockstep`` would, without a log
file. Valve activity comes from the run summary (command and measured-pressure travel over the brake
phase).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from rigctl.config import load_rig_config
from rigctl.control.manoeuvre import AntiskidSpec, BrakeLaw, Manoeuvre
from rigctl.control.runner import RunOptions, run_manoeuvre
from rigctl.sim.scenario import AdhesionChange, Scenario

if TYPE_CHECKING:
    from rigctl.campaign.bench import BenchCell


def cell_manoeuvre(
    cell: BenchCell, controller: str, max_brake_s: float = 120.0
) -> tuple[Manoeuvre, Scenario]:
    m = Manoeuvre(
        name="bench",
        v0_kmh=cell.v0_kmh,
        axle_load_t=cell.axle_load_t,
        max_brake_s=max_brake_s,
        brake=BrakeLaw(pressure_bar=8.0, ramp_s=1.0),
        antiskid=AntiskidSpec(
            enabled=controller != "none", controller=controller if controller != "none" else "default"
        ),
        # the bench judges lock time itself (and `none` slides on purpose): the watchdog must not end the cell
        wheel_lock_limit_s=600.0,
    )
    sc = Scenario(
        friction_law=cell.law,
        mu0=cell.mu0,
        adhesion=[AdhesionChange(from_m=a.from_m, to_m=a.to_m, mu0=a.mu0) for a in cell.adhesion],
    )
    return m, sc


def run_cell_stack(
    cell: BenchCell,
    controller: str,
    seed: int = 0,
    max_brake_s: float = 120.0,
    log_dir: Path | None = None,
) -> dict[str, Any]:
    """Run one cell on the full stack: the run summary (``s_stop_m``, ``wheel_lock_s``, ``max_creepage``,
    ``valve_travel_bar`` = Σ|Δ command|, ``pressure_travel_bar`` = Σ|Δ measured pressure| over the brake
    phase, …) plus ``stopped`` (the manoeuvre ended normally; a brake phase longer than ``max_brake_s`` ends
    as a fault, with no stop distance). ``log_dir``: write the run's MCAP there (a campaign keeps the logs of
    failed cells)."""
    rig = load_rig_config()
    m, sc = cell_manoeuvre(cell, controller, max_brake_s)
    res = run_manoeuvre(
        m,
        rig,
        RunOptions(
            backend="sim", clock="lockstep", scenario=sc, controller=controller, seed=seed, log_dir=log_dir
        ),
    )
    s = dict(res.summary)
    s["stopped"] = res.exit_code == 0
    return s
