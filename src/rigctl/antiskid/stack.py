"""Bench cells on the full stack: the manoeuvre runner in lockstep on the simulated plant (virtual bus).

Each cell becomes a manoeuvre (V0, axle load, 8 bar by a 1 s ramp, the controller under test) and a
scenario (friction law, μ0, the adhesion changes along the distance), run by
:func:`rigctl.control.runner.run_manoeuvre` exactly as ``rigctl run --clock lockstep`` would, without a log
file. Valve activity is summed from the loop's per-cycle measured caliper pressure.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from rigctl.config import load_rig_config
from rigctl.control.manoeuvre import AntiskidSpec, BrakeLaw, Manoeuvre
from rigctl.control.runner import RunOptions, run_manoeuvre
from rigctl.sim.scenario import AdhesionChange, Scenario

if TYPE_CHECKING:
    from rigctl.antiskid.bench import BenchCell


def cell_manoeuvre(cell: BenchCell, controller: str) -> tuple[Manoeuvre, Scenario]:
    m = Manoeuvre(
        name="bench",
        v0_kmh=cell.v0_kmh,
        axle_load_t=cell.axle_load_t,
        brake=BrakeLaw(pressure_bar=8.0, ramp_s=1.0),
        antiskid=AntiskidSpec(enabled=controller != "none", controller=controller if controller != "none" else "default"),
    )
    sc = Scenario(
        friction_law=cell.law,
        mu0=cell.mu0,
        adhesion=[AdhesionChange(from_m=a.from_m, to_m=a.to_m, mu0=a.mu0) for a in cell.adhesion],
    )
    return m, sc


def run_cell_stack(cell: BenchCell, controller: str, seed: int = 0) -> dict[str, Any]:
    """Run one cell on the full stack; the run summary's metrics plus ``valve_travel_bar`` and ``stopped``."""
    rig = load_rig_config()
    m, sc = cell_manoeuvre(cell, controller)
    travel = [0.0, None]

    def on_cycle(loop: Any) -> None:
        st = getattr(loop, "state", None)
        p = getattr(st, "pressure_bar", None)
        if p is None:
            return
        if travel[1] is not None:
            travel[0] += abs(p - travel[1])
        travel[1] = p

    res = run_manoeuvre(
        m, rig, RunOptions(backend="sim", clock="lockstep", scenario=sc, controller=controller, seed=seed,
                           log_dir=None, on_cycle=on_cycle)
    )
    s = dict(res.summary)
    s.setdefault("valve_travel_bar", travel[0])
    s["stopped"] = res.exit_code == 0
    return s
