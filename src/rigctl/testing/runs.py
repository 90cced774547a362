"""Runs for tests: a manoeuvre + scenario in lockstep in this process, and bench cells judged as the bench does.

Why in-process lockstep: a test must be deterministic and cheap. Lockstep advances the simulated plant to
each deadline in the loop's own thread (``docs/architecture.md``, "Clocks"), so the same manoeuvre, scenario,
controller and seed give the same numbers on any machine, and a run costs only CPU time.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rigctl.base.yamlio import validate_data
from rigctl.campaign import bench as _bench
from rigctl.campaign.bench import BenchCell, CellResult
from rigctl.config import RigConfig, load_rig_config
from rigctl.control.loop import LoopEvent
from rigctl.control.manoeuvre import Manoeuvre, load_manoeuvre
from rigctl.sim.scenario import Scenario, load_scenario

if TYPE_CHECKING:
    from _pytest.mark import MarkDecorator

    from rigctl.runlog.reader import Run

ManoeuvreLike = Manoeuvre | Mapping[str, Any] | str | Path
ScenarioLike = Scenario | Mapping[str, Any] | str | Path | None


def _manoeuvre(m: ManoeuvreLike) -> Manoeuvre:
    if isinstance(m, Manoeuvre):
        return m
    if isinstance(m, str | Path):
        return load_manoeuvre(m)
    return validate_data(Manoeuvre, dict(m), "manoeuvre")


def _scenario(sc: ScenarioLike) -> Scenario:
    if isinstance(sc, Scenario):
        return sc
    if sc is None or isinstance(sc, str | Path):
        return load_scenario(sc)
    return validate_data(Scenario, dict(sc), "scenario")


@dataclass
class RunOutcome:
    """One run's results: what ``rigctl run --json`` prints, and the per-cycle ``/rig/state`` columns."""

    summary: dict[str, Any]
    columns: dict[str, np.ndarray]
    """``/rig/state`` per cycle as arrays (``t_s``, ``phase`` (str), ``roller_speed_mps``, ``wheel_speed_mps``,
    ``creepage``, ``pressure_cmd_bar``, ``pressure_bar``, ``brake_demand_bar``, …: ``rigctl.control.loop``'s
    ``STATE_FIELDS``) — the same numbers the log's ``/rig/state`` topic holds."""
    exit_code: int
    log_path: Path | None
    events: list[LoopEvent]
    manoeuvre: Manoeuvre
    scenario: Scenario
    _run: Any = field(default=None, repr=False)

    @property
    def result(self) -> str:
        """``ok``, ``fault`` or ``aborted``."""
        return str(self.summary["result"])

    @property
    def cause(self) -> str | None:
        return self.summary.get("cause")

    @property
    def label(self) -> str:
        return f"{self.manoeuvre.name} × controller {self.summary.get('controller')!r}"

    def brake_columns(self) -> dict[str, np.ndarray]:
        """The columns over the brake phase only (from brake application to the stop)."""
        sel = self.columns["phase"] == "brake"
        return {k: v[sel] for k, v in self.columns.items()}

    def log(self) -> Run:
        """The run's MCAP log, read back (every topic: ``.state``, ``.control[name]``, ``.truth``, ``.frames``);
        only for runs made with a log directory."""
        if self.log_path is None:
            raise ValueError("this run wrote no log (run it with log_dir=...)")
        if self._run is None:
            from rigctl.runlog.reader import read_run

            self._run = read_run(self.log_path)
        return self._run

    def plot(self, path: str | Path) -> Path:
        """A PNG of speeds, creepage and pressure over the run (what a failing test points to)."""
        return plot_columns(path, self.label, self.columns)


def run_lockstep(
    manoeuvre: ManoeuvreLike,
    scenario: ScenarioLike = None,
    *,
    controller: str | None = None,
    params: Mapping[str, Any] | None = None,
    seed: int = 0,
    rig: RigConfig | None = None,
    log_dir: str | Path | None = None,
) -> RunOutcome:
    """Run ``manoeuvre`` (file, mapping or model) on the simulated plant under ``scenario`` (file, mapping,
    model; None = dry rail) in lockstep, in this process.

    ``controller`` (any spec ``rigctl.antiskid.get_controller`` takes; ``"none"`` = no anti-skid) and
    ``params`` replace the manoeuvre's ``antiskid`` section. ``log_dir``: write the MCAP log there.
    Invalid input raises ``ConfigError`` naming the field, as ``rigctl run`` does.
    """
    from rigctl.control.runner import RunOptions, run_manoeuvre

    m = _manoeuvre(manoeuvre)
    if controller is not None or params is not None:
        spec = controller if controller is not None else m.antiskid.controller
        antiskid = {
            "enabled": spec != "none",
            "controller": "default" if spec == "none" else spec,
            "params": dict(params or {}),
        }
        m = validate_data(Manoeuvre, {**m.model_dump(mode="python"), "antiskid": antiskid}, "manoeuvre")
    if m.antiskid.enabled:
        from rigctl.antiskid import check_controller

        check_controller(m.antiskid.controller, m.antiskid.params, source="manoeuvre: antiskid")
    sc = _scenario(scenario)
    res = run_manoeuvre(
        m,
        rig or load_rig_config(),
        RunOptions(
            backend="sim",
            clock="lockstep",
            scenario=sc,
            seed=seed,
            log_dir=Path(log_dir) if log_dir is not None else None,
        ),
    )
    cols = {k: np.asarray(v) for k, v in res.loop.columns.items()}
    return RunOutcome(
        summary=res.summary,
        columns=cols,
        exit_code=res.exit_code,
        log_path=res.log_path,
        events=list(res.loop.events),
        manoeuvre=m,
        scenario=sc,
    )


# ---------------------------------------------------------------------------------------------- bench cells


def cell_id(cell: BenchCell) -> str:
    """A test id for a cell: its name without spaces (``mu0.07-200km/h-12t``)."""
    return cell.name.replace(" ", "-")


def bench_cells(
    quick: bool = False,
    select: str | Sequence[str] | None = None,
    *,
    cell_set: str = "matrix",
    programme: str | Path | None = None,
) -> list[BenchCell]:
    """The bench's cells (``quick``: the 6-cell subset of the matrix, the programme's ``quick: true`` cells),
    optionally only those matching shell patterns (``"mu0.07*"``, ``["drop*", "patch*"]``), in bench order.
    ``cell_set``: ``"matrix"`` (today's μ0 × V0 × load), ``"programme"`` (the EN 15595-style programme) or
    ``"all"``; ``programme``: a programme file or folder of one's own instead of the shipped one."""
    import fnmatch

    if cell_set not in _bench.CELL_SETS:
        raise ValueError(f"cell_set must be one of {_bench.CELL_SETS}, not {cell_set!r}")
    cells = _bench.bench_cells(cell_set, quick=quick, programme=Path(programme) if programme else None)
    if select is None:
        return cells
    pats = [select] if isinstance(select, str) else list(select)
    return [c for c in cells if any(fnmatch.fnmatchcase(c.name, p) for p in pats)]


def parametrize_cells(
    quick: bool = False,
    select: str | Sequence[str] | None = None,
    controllers: Sequence[str] | None = None,
    *,
    cell_set: str = "matrix",
    programme: str | Path | None = None,
) -> MarkDecorator:
    """``@parametrize_cells(...)`` over bench cells (``bench_cells``'s arguments): the test takes ``cell``
    (a ``BenchCell``), and with ``controllers`` also ``controller``; ids are ``cell`` or ``cell[controller]``."""
    import pytest

    cells = bench_cells(quick, select, cell_set=cell_set, programme=programme)
    if not cells:
        raise ValueError(f"no bench cell matches {select!r}")
    if controllers is None:
        return pytest.mark.parametrize("cell", cells, ids=[cell_id(c) for c in cells])
    pairs = [(c, k) for c in cells for k in controllers]
    return pytest.mark.parametrize(
        ("cell", "controller"), pairs, ids=[f"{cell_id(c)}[{k}]" for c, k in pairs]
    )


@dataclass
class CellOutcome:
    """One bench cell × controller, judged like ``rigctl bench antiskid`` (``result`` is its row)."""

    cell: BenchCell
    controller: str
    plant: str
    result: CellResult

    @property
    def passed(self) -> bool:
        return self.result.passed

    def plot(self, path: str | Path) -> Path:
        """A PNG of the cell's run. Runs are deterministic, so the run is made again with its trace kept
        (the bench keeps only figures)."""
        label = f"{self.cell.name} × controller {self.controller!r} ({self.plant})"
        from rigctl.campaign.oracle import ideal_stop

        ideal = ideal_stop(self.cell.case())
        max_brake_s = _bench.MAX_BRAKE_FACTOR * ideal.t_stop_s + 10.0
        if self.plant == "stack":
            from rigctl.campaign.stack import cell_manoeuvre

            m, sc = cell_manoeuvre(self.cell, self.controller, max_brake_s)
            return plot_columns(path, label, run_lockstep(m, sc, controller=self.controller).columns)
        from rigctl.antiskid import get_controller
        from rigctl.campaign.harness import run_brake

        _, tr = run_brake(self.cell.case(max_brake_s), get_controller(self.controller), keep_trace=True)
        assert tr is not None
        return plot_trace(
            path, label, tr.t_s, tr.roller_mps, tr.wheel_mps, tr.creepage, tr.cmd_bar, tr.pressure_bar
        )


def run_cell(cell: BenchCell, controller: str = "default", *, plant: str = "stack") -> CellOutcome:
    """One cell with one controller (any spec) on ``plant`` (``stack``: the full stack in lockstep, as the
    bench's default; ``model``: the fast harness), judged against the oracle's ideal stop."""
    return CellOutcome(cell, controller, plant, _bench.run_cell(cell, controller, plant))


def plot_columns(path: str | Path, title: str, c: Mapping[str, Any]) -> Path:
    """:func:`plot_trace` of a run log's ``/rig/state`` columns."""
    return plot_trace(
        path,
        title,
        c["t_s"],
        c["roller_speed_mps"],
        c["wheel_speed_mps"],
        c["creepage"],
        c["pressure_cmd_bar"],
        c["pressure_bar"],
    )


def plot_trace(
    path: str | Path,
    title: str,
    t_s: Any,
    roller_mps: Any,
    wheel_mps: Any,
    creepage: Any,
    cmd_bar: Any,
    pressure_bar: Any,
) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    t = np.asarray(t_s, dtype=float)
    fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    a1.plot(t, roller_mps, label="roller")
    a1.plot(t, wheel_mps, "--", label="wheel")
    a1.set_ylabel("speed m/s")
    a1.legend(fontsize=8)
    cr = np.asarray(creepage, dtype=float)
    a2.plot(t, np.where(np.isfinite(cr), cr, math.nan))
    a2.set_ylabel("creepage")
    a2.set_yscale("symlog", linthresh=0.01)
    a3.plot(t, cmd_bar, "--", label="command")
    a3.plot(t, pressure_bar, label="measured")
    a3.set_ylabel("pressure bar")
    a3.set_xlabel("t s")
    a3.legend(fontsize=8)
    for a in (a1, a2, a3):
        a.grid(True, alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(p, dpi=90)
    plt.close(fig)
    return p
