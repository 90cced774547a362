"""The anti-skid bench: every controller (and none) over a matrix of rail conditions, speeds and loads.

Each cell is one braking from V0 with 8 bar demanded (1 s ramp), judged against the oracle's ideal stop
(``oracle.py``): stop distance, ideal distance, their ratio, wheel-lock time (wheel below 10 % of the roller
speed while the roller is above 0.5 m/s, as the run summary counts it), peak creepage, and valve activity
(Σ|Δ command| and the measured caliper pressure travel Σ|Δp|, an air-use proxy). Cells run in parallel
processes (one per core).

Two plants: ``stack`` — the full stack in lockstep (simulated plant on the in-process bus, drivers,
estimator, loop, interlocks: ``rigctl.control`` runner); ``model`` — the fast harness of ``harness.py``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from rigctl.antiskid import get_controller
from rigctl.campaign.figures import RELEASE_LIMIT_S
from rigctl.campaign.harness import AdhesionStep, BrakeCase, run_brake
from rigctl.campaign.oracle import ideal_stop
from rigctl.campaign.programme import ProgrammeCell, load_programme, to_steps
from rigctl.can.limits import VALVE_MAX_BAR
from rigctl.model.similitude import axle_load_t_to_rig_kg, kmh_to_rig_mps

MU0S = (0.4, 0.2, 0.14, 0.07)
V0S_KMH = (50.0, 100.0, 150.0, 200.0)
LOADS_T = (12.0, 16.0, 22.5)
DEMAND_BAR = VALVE_MAX_BAR
RATIO_LIMIT = 1.10
RATIO_AIM = 1.05
MEAN_RATIO_LIMIT = 1.05
MEAN_MIN_CELLS = 10
"""The mean-ratio criterion applies from this many cells on (the matrix, the programme)."""
LOCK_LIMIT_S = 0.1
REFERENCE_LIMIT = 1.05
"""Where a cell is out of reach on this valve, ``default`` is held within this × the causal reference."""
V0_TOLERANCE = 0.002
"""The brake must start at V0 within ±0.2 %."""
MAX_BRAKE_FACTOR = 4.0
"""A run is given this many times the ideal stop time (plus 10 s) to stop: a locked wheel on wet rail slides
for minutes (sliding μ at 200 km/h is a few % of μ0), and its distance would only say "far"."""


@dataclass(frozen=True)
class BenchCell:
    """One braking condition at full scale (the rig runs its similitude values)."""

    name: str
    v0_kmh: float
    axle_load_t: float
    mu0: float
    law: str = "fingberg"
    adhesion: tuple[AdhesionStep, ...] = ()
    ramp_s: float = 1.0
    valve_lag_factor: float = 1.0
    valve_dead_time_factor: float = 1.0
    noise_factor: float = 1.0
    seed: int = 0
    kind: str = "matrix"
    """``matrix`` (today's μ0 × V0 × load, drop, patch) or one of the programme's kinds."""

    @property
    def group(self) -> str:
        return "matrix" if self.kind == "matrix" else "programme"

    def case(self, max_brake_s: float = 120.0) -> BrakeCase:
        return BrakeCase(
            v0_mps=kmh_to_rig_mps(self.v0_kmh),
            mass_kg=axle_load_t_to_rig_kg(self.axle_load_t),
            mu0=self.mu0,
            law=self.law,
            adhesion=self.adhesion,
            demand_bar=DEMAND_BAR,
            ramp_s=self.ramp_s,
            max_brake_s=max_brake_s,
            seed=self.seed,
            valve_lag_factor=self.valve_lag_factor,
            valve_dead_time_factor=self.valve_dead_time_factor,
            noise_factor=self.noise_factor,
        )


def _dry_ideal_distance_m(v0_kmh: float, load_t: float) -> float:
    return ideal_stop(BenchCell("probe", v0_kmh, load_t, 0.4).case()).s_stop_m


def drop_cell(v0_kmh: float, load_t: float) -> BenchCell:
    """Dry rail, then μ0 0.4 → 0.07 from 30 % of the dry ideal stop distance to the end (mid-brake drop)."""
    at = round(0.3 * _dry_ideal_distance_m(v0_kmh, load_t), 2)
    return BenchCell(
        f"drop {v0_kmh:.0f}km/h {load_t:g}t", v0_kmh, load_t, 0.4, adhesion=(AdhesionStep(at, None, 0.07),)
    )


def patch_cell(v0_kmh: float, load_t: float) -> BenchCell:
    """Dry rail with a very-low-adhesion patch (μ0 0.07) over 15–45 % of the dry ideal stop distance."""
    s = _dry_ideal_distance_m(v0_kmh, load_t)
    return BenchCell(
        f"patch {v0_kmh:.0f}km/h {load_t:g}t",
        v0_kmh,
        load_t,
        0.4,
        adhesion=(AdhesionStep(round(0.15 * s, 2), round(0.45 * s, 2), 0.07),),
    )


def programme_cell(c: ProgrammeCell) -> BenchCell:
    """A programme cell (``sim/scenarios/programme/*.yaml``) as a bench cell."""
    return BenchCell(
        name=c.name,
        v0_kmh=c.v0_kmh,
        axle_load_t=c.axle_load_t,
        mu0=c.scenario.mu0,
        law=c.scenario.friction_law,
        adhesion=to_steps(c.adhesion()),
        ramp_s=c.ramp_s,
        valve_lag_factor=c.realism.valve_lag_factor,
        valve_dead_time_factor=c.realism.valve_dead_time_factor,
        noise_factor=c.realism.noise_factor,
        seed=c.seed,
        kind=c.kind,
    )


def bench_programme(quick: bool = False, directory: Path | None = None) -> list[BenchCell]:
    """The EN 15595-style programme (``programme.py``); ``quick``: the cells marked ``quick: true``."""
    return [programme_cell(c) for c in load_programme(directory) if c.quick or not quick]


CELL_SETS = ("all", "matrix", "programme")


def bench_cells(which: str = "all", quick: bool = False, programme: Path | None = None) -> list[BenchCell]:
    """Today's matrix, the programme, or both (matrix first). ``programme``: a programme file or folder of
    one's own instead of the shipped ``sim/scenarios/programme`` (same schema; ``quick`` takes its
    ``quick: true`` cells)."""
    cells: list[BenchCell] = []
    if which in ("all", "matrix"):
        cells += bench_matrix(quick=quick)
    if which in ("all", "programme"):
        cells += bench_programme(quick=quick, directory=programme)
    return cells


def bench_matrix(quick: bool = False) -> list[BenchCell]:
    """The issue's matrix (μ0 × V0 × load) plus drop and patch cells; ``quick`` is a 6-cell subset."""
    if quick:
        cells = [
            BenchCell(f"mu{mu0:g} {v:.0f}km/h {t:g}t", v, t, mu0)
            for mu0 in (0.4, 0.07)
            for v in (50.0, 200.0)
            for t in (12.0,)
        ]
        return [*cells, drop_cell(100.0, 16.0), patch_cell(100.0, 16.0)]
    cells = [
        BenchCell(f"mu{mu0:g} {v:.0f}km/h {t:g}t", v, t, mu0)
        for mu0 in MU0S
        for v in V0S_KMH
        for t in LOADS_T
    ]
    extra = [f(v, 16.0) for f in (drop_cell, patch_cell) for v in (100.0, 200.0)]
    return [*cells, *extra]


@dataclass
class CellResult:
    cell: str
    controller: str
    v0_kmh: float
    axle_load_t: float
    mu0: float
    t_stop_s: float
    s_stop_m: float
    ideal_s_m: float
    ratio: float
    wheel_lock_s: float
    max_creepage: float
    valve_travel_bar: float
    """Σ|Δ pressure command| over the brake phase (valve activity)."""
    pressure_travel_bar: float
    """Σ|Δ measured caliper pressure| over the brake phase (the air-use proxy)."""
    stopped: bool
    kind: str = "matrix"
    ramp_s: float = 1.0
    v0_actual_kmh: float = math.nan
    """Roller speed at brake application (full scale): the spin-up must land within ±0.2 % of V0."""
    s_stop_norm_m: float = math.nan
    """Stop distance normalised to the nominal V0, s·(V0/V0_actual)²."""
    adhesion_utilisation_pct: float = math.nan
    longest_release_s: float = math.nan
    """Longest continuous brake release (EN 15595's limit: 2.0 s on the rig)."""
    dumps: float = math.nan
    fill_travel_bar: float = math.nan
    free_air_l: float = math.nan
    reference_ratio: float = math.nan
    """The causal reference's ratio in the same cell (when it was benched too)."""
    extra: dict[str, float] = field(default_factory=dict)

    @property
    def v0_error(self) -> float:
        return self.v0_actual_kmh / self.v0_kmh - 1.0 if math.isfinite(self.v0_actual_kmh) else 0.0

    @property
    def ratio_limit(self) -> float:
        """1.10 × the oracle; where the causal reference itself is further than 1.10/1.05 from the oracle
        (out of reach on this valve), 1.05 × the reference."""
        ref = self.reference_ratio
        if self.controller != REFERENCE and math.isfinite(ref):
            return max(RATIO_LIMIT, REFERENCE_LIMIT * ref)
        return RATIO_LIMIT

    @property
    def passed(self) -> bool:
        return (
            self.stopped
            and self.ratio <= self.ratio_limit
            and self.wheel_lock_s <= LOCK_LIMIT_S
            and not self.longest_release_s > RELEASE_LIMIT_S
            and abs(self.v0_error) <= V0_TOLERANCE
        )


def _num(x: Any) -> float:
    """A summary number, NaN where the run summary has none (``null``: e.g. no stop within the time)."""
    return math.nan if x is None else float(x)


def run_cell(
    cell: BenchCell, controller: str, plant: str = "model", log_dir: Path | None = None
) -> CellResult:
    """Run one cell with one controller on ``plant`` (``model`` or ``stack``) and judge it.

    A run that does not stop within ``MAX_BRAKE_FACTOR`` × the ideal stop time (+ 10 s) is not ``stopped``;
    its ratio is then infinite (JSON ``null``) and the cell fails. ``log_dir`` (stack only): the run's MCAP
    goes there, written in this thread (a campaign worker keeps the logs of failed cells).
    """
    ideal = ideal_stop(cell.case())  # the valve the plant has (a variant's, too), nominal V0
    max_brake_s = MAX_BRAKE_FACTOR * ideal.t_stop_s + 10.0
    if plant == "stack":
        from rigctl.campaign.stack import run_cell_stack  # the full stack: loaded only when asked for

        m = run_cell_stack(cell, controller, max_brake_s=max_brake_s, log_dir=log_dir, log_inline=True)
    else:
        spec, params = controller_spec(cell, controller)
        ctrl = get_controller(spec, params)
        ctrl.name = controller
        m, _ = run_brake(cell.case(max_brake_s), ctrl)
    stopped = bool(m.get("stopped", True))
    # judged at the nominal V0 (the oracle's): the distance normalised for the speed the stop began from
    s = _num(m.get("s_stop_norm_m", m["s_stop_m"])) if stopped else math.nan
    if stopped and not math.isfinite(s):
        s = _num(m["s_stop_m"])
    return CellResult(
        cell=cell.name,
        controller=controller,
        v0_kmh=cell.v0_kmh,
        axle_load_t=cell.axle_load_t,
        mu0=cell.mu0,
        t_stop_s=_num(m["t_stop_s"]) if stopped else math.nan,
        s_stop_m=_num(m["s_stop_m"]) if stopped else math.nan,
        ideal_s_m=ideal.s_stop_m,
        ratio=s / ideal.s_stop_m if stopped and ideal.s_stop_m > 0 else math.inf,
        wheel_lock_s=_num(m["wheel_lock_s"]),
        max_creepage=_num(m["max_creepage"]),
        valve_travel_bar=_num(m.get("valve_travel_bar")),
        pressure_travel_bar=_num(m.get("pressure_travel_bar")),
        stopped=stopped,
        kind=cell.kind,
        ramp_s=cell.ramp_s,
        v0_actual_kmh=_num(m.get("v0_actual_kmh")),
        s_stop_norm_m=_num(m.get("s_stop_norm_m")) if stopped else math.nan,
        adhesion_utilisation_pct=_num(m.get("adhesion_utilisation_pct")),
        longest_release_s=_num(m.get("longest_release_s")),
        dumps=_num(m.get("dumps")),
        fill_travel_bar=_num(m.get("fill_travel_bar")),
        free_air_l=_num(m.get("free_air_l")),
    )


REFERENCE = "reference"
"""Bench name of the causal reference (``reference.py``): told the cell's true adhesion, same valve/sensors."""


def controller_spec(cell: BenchCell, controller: str) -> tuple[str, dict[str, Any] | None]:
    """What ``rigctl.antiskid.get_controller`` builds for ``controller`` in ``cell`` (spec, params)."""
    if controller == REFERENCE:
        from rigctl.campaign.reference import SPEC, reference_params

        return SPEC, reference_params(cell.mu0, cell.law, [(a.from_m, a.to_m, a.mu0) for a in cell.adhesion])
    return controller, None


def _run_job(job: tuple[BenchCell, str, str]) -> CellResult:
    return run_cell(*job)


def run_bench(
    cells: Iterable[BenchCell],
    controllers: Iterable[str],
    plant: str = "model",
    jobs: int | None = None,
    progress: Callable[[CellResult], None] | None = None,
) -> list[CellResult]:
    """Every (cell, controller) pair, in ``jobs`` processes (default: the CPU count); results in job order."""
    work = [(c, name, plant) for c in cells for name in controllers]
    n = jobs or os.cpu_count() or 1
    results: list[CellResult] = []
    if n <= 1:
        for job in work:
            r = _run_job(job)
            results.append(r)
            if progress:
                progress(r)
        return results
    with ProcessPoolExecutor(max_workers=n) as pool:
        for r in pool.map(_run_job, work, chunksize=1):
            results.append(r)
            if progress:
                progress(r)
    return results


def _summary_of(rs: list[CellResult]) -> dict[str, Any]:
    mean_ratio = sum(r.ratio for r in rs) / len(rs)
    util = [r.adhesion_utilisation_pct for r in rs if math.isfinite(r.adhesion_utilisation_pct)]
    return {
        "cells": len(rs),
        "max_ratio": max(r.ratio for r in rs),
        "mean_ratio": mean_ratio,
        "max_wheel_lock_s": max(r.wheel_lock_s for r in rs),
        "max_release_s": max(
            (r.longest_release_s for r in rs if math.isfinite(r.longest_release_s)), default=0.0
        ),
        "max_v0_error": max(abs(r.v0_error) for r in rs),
        "mean_utilisation_pct": sum(util) / len(util) if util else math.nan,
        "free_air_l": sum(r.free_air_l for r in rs if math.isfinite(r.free_air_l)),
        "cells_passed": sum(r.passed for r in rs),
        # the mean is a programme-wide figure: a subset of a few cells (--cells) is judged cell by cell only
        "pass": all(r.passed for r in rs) and (len(rs) < MEAN_MIN_CELLS or mean_ratio <= MEAN_RATIO_LIMIT),
    }


def attach_reference(results: list[CellResult]) -> None:
    """Give every result the causal reference's ratio of its cell (if the reference was benched)."""
    ref = {r.cell: r.ratio for r in results if r.controller == REFERENCE}
    for r in results:
        r.reference_ratio = ref.get(r.cell, math.nan)


def summarise(results: list[CellResult]) -> dict[str, dict[str, Any]]:
    """Per controller: worst and mean ratio, worst lock and release time, worst V0 error, mean utilisation,
    cells passing, and the acceptance verdict (every cell passes and the mean ratio ≤ 1.05); then the same
    per cell group (``matrix``, ``programme``) under ``groups``."""
    out: dict[str, dict[str, Any]] = {}
    for name in dict.fromkeys(r.controller for r in results):
        rs = [r for r in results if r.controller == name]
        out[name] = _summary_of(rs)
        groups = {}
        for g in ("matrix", "programme"):
            sub = [r for r in rs if (r.kind == "matrix") == (g == "matrix")]
            if sub:
                groups[g] = _finite_or_none(_summary_of(sub))
        out[name]["groups"] = groups
    return out


def _finite_or_none(d: dict[str, Any]) -> dict[str, Any]:
    """JSON has no NaN/Infinity: a number the run could not give (no stop) becomes ``null``."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def results_json(results: list[CellResult], plant: str) -> dict[str, Any]:
    attach_reference(results)
    rows = []
    for r in results:
        d = asdict(r)
        d.pop("extra")
        d["ratio_limit"] = r.ratio_limit
        d["pass"] = r.passed
        rows.append(_finite_or_none(d))
    return {
        "plant": plant,
        "demand_bar": DEMAND_BAR,
        "limits": {
            "ratio": RATIO_LIMIT,
            "ratio_aim": RATIO_AIM,
            "mean_ratio": MEAN_RATIO_LIMIT,
            "wheel_lock_s": LOCK_LIMIT_S,
            "release_s": RELEASE_LIMIT_S,
            "reference": REFERENCE_LIMIT,
            "v0_tolerance": V0_TOLERANCE,
        },
        "results": rows,
        "summary": {k: _finite_or_none(v) for k, v in summarise(results).items()},
    }
