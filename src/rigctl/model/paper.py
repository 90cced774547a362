"""Reproduce every table of the paper with the model: paper value beside model value, % error.

Each table's inputs (speeds, masses, torques, laws) and values come from ``sim/reference`` (never from code).
Withheld rows carry the model's prediction only. ``rigctl paper`` prints what this module computes.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from scipy.integrate import solve_ivp

from rigctl.model.caliper import pad_friction_force
from rigctl.model.friction import make_law
from rigctl.model.offline import optimum, simulate_brake, sliding_threshold_nm
from rigctl.model.params import PlantParams
from rigctl.model.reference import is_withheld, load_reference
from rigctl.model.similitude import kmh_to_rig_mps

DEG = math.pi / 180.0


@dataclass
class Cell:
    """One quantity of one row: the paper's value (or the bracket it implies) and the model's."""

    name: str
    unit: str
    model: float
    paper: float | None = None
    paper_range: tuple[float, float] | None = None
    """For a quantity the paper only brackets (a sliding threshold): [last not sliding, first sliding]."""

    @property
    def err_pct(self) -> float | None:
        """Model vs paper in %; against a bracket, 0 inside it, else the distance to its nearest end."""
        if self.paper_range is not None:
            lo, hi = self.paper_range
            if lo <= self.model <= hi:
                return 0.0
            ref = lo if self.model < lo else hi
            return 100.0 * (self.model / ref - 1.0)
        if self.paper is None or self.paper == 0.0:
            return None
        return 100.0 * (self.model / self.paper - 1.0)

    def as_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name, "unit": self.unit, "model": self.model}
        if self.paper is not None:
            out["paper"] = self.paper
        if self.paper_range is not None:
            out["paper_range"] = list(self.paper_range)
        out["err_pct"] = self.err_pct
        return out


@dataclass
class PaperRow:
    label: str
    cells: list[Cell]
    withheld: bool = False
    note: str = ""
    acceptance: str | None = None
    """The acceptance criterion this row is held to (e.g. "3 %"), None if it is informative only."""

    def as_json(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "withheld": self.withheld,
            "note": self.note,
            "acceptance": self.acceptance,
            "cells": [c.as_json() for c in self.cells],
        }


@dataclass
class PaperTable:
    number: int
    title: str
    rows: list[PaperRow] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def as_json(self) -> dict[str, Any]:
        return {
            "table": self.number,
            "title": self.title,
            "notes": self.notes,
            "rows": [r.as_json() for r in self.rows],
        }


# --- Table 1: a single inertia braked by the pads, no contact -----------------------------------------------
def _table1(ref: dict[str, Any], params: PlantParams) -> PaperTable:
    cp = params.caliper
    j = float(ref["inertia_kgm2"])
    fn_max = float(ref["max_normal_force_n"])
    ramp = float(ref["ramp_s"])
    rb = cp.braking_radius_m
    torque = cp.count * cp.pad_mu * fn_max * rb
    alpha = torque / j
    table = PaperTable(1, ref["title"], notes=[ref["note"].strip()])
    for row in ref["rows"]:
        w0 = float(row["omega0_deg_s"]) * DEG

        def rhs(t: float, y: list[float]) -> list[float]:
            fn = fn_max * min(max(t / ramp, 0.0), 1.0)
            return [-cp.count * rb * pad_friction_force(y[0] * rb, fn, cp.pad_mu, cp.chi_n_per_mps) / j]

        def stop(t: float, y: list[float]) -> float:
            return y[0] - 1e-4

        stop.terminal = True  # type: ignore[attr-defined]
        first = solve_ivp(rhs, (0.0, ramp), [w0], method="LSODA", rtol=1e-9, atol=1e-9, events=stop)
        if len(first.t_events[0]):
            ts = float(first.t_events[0][0])
            w1 = 0.0
        else:
            w1 = float(first.y[0, -1])
            second = solve_ivp(rhs, (ramp, 60.0), [w1], method="LSODA", rtol=1e-9, atol=1e-9, events=stop)
            ts = float(second.t_events[0][0])
        # analytic: a linear torque ramp, then constant deceleration alpha
        w1_an = w0 - 0.5 * alpha * ramp
        ta = ramp + w1_an / alpha if w1_an > 0 else math.sqrt(2.0 * w0 * ramp / alpha)
        table.rows.append(
            PaperRow(
                f"{row['label']} ω0 {row['omega0_deg_s']} deg/s",
                [
                    Cell("ω at t1", "rad/s", w1, float(row["omega1_radps"])),
                    Cell("t1−ts", "s", ts - ramp, float(row["t1_minus_ts_s"])),
                    Cell("ts numerical", "s", ts, float(row["ts_s"])),
                    Cell("ta analytical", "s", ta, float(row["ta_s"])),
                ],
                acceptance="reproduced",
            )
        )
    return table


# --- Table 2: laws at 100 km/h -------------------------------------------------------------------------------
def _table2(ref: dict[str, Any], params: PlantParams) -> PaperTable:
    m = float(ref["mass_kg"])
    v0 = kmh_to_rig_mps(float(ref["v0_kmh"]))
    mu0 = float(ref["mu0"])
    table = PaperTable(
        2,
        ref["title"],
        notes=[
            "Cb and F/μN: the model's optimum; t_stop and s_stop: the model braking at the paper's Cb.",
            "For a law whose μ never falls (constant) the optimum is where F reaches 0.99·μ0·N.",
        ],
    )
    for row in ref["rows"]:
        law = make_law(row["law"], mu0)
        opt = optimum(params, m, law, v0)
        res = simulate_brake(params, m, law, v0, torque_nm=float(row["torque_nm"]))
        accept = "2 %" if row["law"] in ("periard", "constant") else None
        table.rows.append(
            PaperRow(
                row["law"],
                [
                    Cell("Cb", "Nm", opt.torque_nm, float(row["torque_nm"])),
                    Cell("F/μN", "", opt.force_ratio, float(row["force_ratio"])),
                    Cell("t_stop", "s", res.t_stop_s, float(row["t_stop_s"])),
                    Cell("s_stop", "m", res.s_stop_m, float(row["s_stop_m"])),
                ],
                note=f"optimum creepage {opt.creepage_pct:.3f} %" + (" (slid)" if res.slid else ""),
                acceptance=accept,
            )
        )
    text = ref.get("text", {}).get("optimum_creepage_pct", {})
    if text:
        parts = []
        for name, val in text.items():
            o = optimum(params, m, make_law(name, mu0), v0)
            parts.append(f"{name} {o.creepage_pct:.3f} % (text {val} %)")
        table.notes.append("optimum creepage: " + ", ".join(parts))
    return table


# --- Table 3: stop time and distance against torque ----------------------------------------------------------
def _table3(ref: dict[str, Any], params: PlantParams) -> PaperTable:
    m = float(ref["mass_kg"])
    law = make_law(ref["law"], float(ref["mu0"]))
    table = PaperTable(
        3,
        ref["title"],
        notes=[
            "t_stop counted from 0.76 s, s_stop from 1.20 s before the ramp (docs/model.md).",
            "Sliding rows are informative only (the acceptance compares the sliding threshold itself).",
        ],
    )
    brackets: dict[int, list[float]] = {}
    for row in ref["rows"]:
        c = float(row["torque_nm"])
        for kmh in ref["v0_kmh"]:
            key = f"v{kmh}"
            if key not in row:
                continue
            paper_slides = key in row.get("slides", [])
            t_p, s_p = (float(x) for x in row[key])
            res = simulate_brake(params, m, law, kmh_to_rig_mps(kmh), torque_nm=c)
            lo_hi = brackets.setdefault(kmh, [0.0, math.inf])
            if paper_slides:
                lo_hi[1] = min(lo_hi[1], c)
            else:
                lo_hi[0] = max(lo_hi[0], c)
            flags = ("paper slides" if paper_slides else "") + (", model slides" if res.slid else "")
            table.rows.append(
                PaperRow(
                    f"{c:g} Nm, {kmh} km/h",
                    [Cell("t_stop", "s", res.t_stop_s, t_p), Cell("s_stop", "m", res.s_stop_m, s_p)],
                    note=flags.strip(", "),
                    acceptance=None if (paper_slides or res.slid) else "3 %",
                )
            )
    for kmh, (lo, hi) in sorted(brackets.items()):
        th = sliding_threshold_nm(params, m, law, kmh_to_rig_mps(kmh))
        table.rows.append(
            PaperRow(
                f"sliding threshold {kmh} km/h",
                [Cell("threshold", "Nm", th, paper_range=(lo, hi))],
                note=f"paper brackets {lo:g}–{hi:g} Nm",
                acceptance="3 %",
            )
        )
    return table


# --- Tables 4 and 5: optimum against speed and μ0 -------------------------------------------------------------
def _optimum_cells(
    params: PlantParams, m: float, law_name: str, mu0: float, v0: float, row: dict[str, Any]
) -> list[Cell]:
    opt = optimum(params, m, make_law(law_name, mu0), v0)
    withheld = is_withheld(row)

    def pv(key: str) -> float | None:
        return None if withheld else float(row[key])

    return [
        Cell("ξ_max", "%", opt.creepage_pct, pv("creepage_pct")),
        Cell("F_max", "N", opt.creep_force_n, pv("creep_force_n")),
        Cell("F/μN", "", opt.force_ratio, pv("force_ratio")),
        Cell("Cb", "Nm", opt.torque_nm),
    ]


def _table4(ref: dict[str, Any], params: PlantParams) -> PaperTable:
    m, mu0 = float(ref["mass_kg"]), float(ref["mu0"])
    table = PaperTable(
        4, ref["title"], notes=["The optimum is reached at the end of the 1 s ramp (see docs)."]
    )
    for row in ref["rows"]:
        v0 = kmh_to_rig_mps(float(row["v0_kmh"]))
        table.rows.append(
            PaperRow(
                f"{row['v0_kmh']} km/h", _optimum_cells(params, m, ref["law"], mu0, v0, row), acceptance="5 %"
            )
        )
    return table


def _table5(ref: dict[str, Any], params: PlantParams) -> PaperTable:
    m = float(ref["mass_kg"])
    v0 = kmh_to_rig_mps(float(ref["v0_kmh"]))
    table = PaperTable(5, ref["title"])
    for row in ref["rows"]:
        w = is_withheld(row)
        table.rows.append(
            PaperRow(
                f"μ0 {row['mu0']}",
                _optimum_cells(params, m, ref["law"], float(row["mu0"]), v0, row),
                withheld=w,
                note="withheld: prediction" if w else "",
                acceptance=None if w else "5 %",
            )
        )
    return table


# --- Table 6: effect of the axle load --------------------------------------------------------------------------
def _table6(ref: dict[str, Any], params: PlantParams) -> PaperTable:
    law = make_law(ref["law"], float(ref["mu0"]))
    table = PaperTable(
        6,
        ref["title"],
        notes=["Cb is the model's optimum; t_stop, s_stop and Ẍ the model braking at 0.999·Cb."],
    )
    for row in ref["rows"]:
        m, v0 = float(row["mass_kg"]), float(row["v0_mps"])
        w = is_withheld(row)
        opt = optimum(params, m, law, v0)
        res = simulate_brake(params, m, law, v0, torque_nm=0.999 * opt.torque_nm)

        def pv(key: str, row: dict[str, Any] = row, w: bool = w) -> float | None:
            return None if w else float(row[key])

        table.rows.append(
            PaperRow(
                f"{v0:g} m/s, {m:g} kg",
                [
                    Cell("Cb", "Nm", opt.torque_nm, pv("torque_nm")),
                    Cell("t_stop", "s", res.t_stop_s, pv("t_stop_s")),
                    Cell("s_stop", "m", res.s_stop_m, pv("s_stop_m")),
                    Cell("Ẍ", "m/s²", res.decel_mps2, pv("decel_mps2")),
                ],
                withheld=w,
                note=("withheld: prediction" if w else "") + (" (slid)" if res.slid else ""),
            )
        )
    return table


_BUILDERS = {1: _table1, 2: _table2, 3: _table3, 4: _table4, 5: _table5, 6: _table6}


def reproduce(params: PlantParams | None = None, tables: Iterable[int] | None = None) -> list[PaperTable]:
    """Tables ``tables`` (default all, 1–6) reproduced with ``params`` (default: the shipped defaults)."""
    p = params or PlantParams()
    ref = load_reference()
    out = []
    for n in tables or sorted(_BUILDERS):
        if n not in _BUILDERS:
            raise ValueError(f"no table {n} (valid: 1–6)")
        out.append(_BUILDERS[n](ref[f"table{n}"], p))
    return out
