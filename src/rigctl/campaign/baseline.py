"""Cell-by-cell comparison of a bench run with an earlier one (``rigctl bench antiskid --baseline OLD.json``).

Rows are matched by (cell, controller). A ratio that moved by more than ``RATIO_EPS`` is better or worse; so is
a wheel lock or brake release that crossed its limit, or a run that stopped / no longer stops. Cells only in
one of the two runs are listed as new / gone. The verdict on the matrix part of the acceptance ("not worse
than today on any cell by more than 0.01") is ``worse_than_limit``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rigctl.base.errors import ConfigError

RATIO_EPS = 0.005
"""Ratio changes below this are run-to-run noise of the figures (seeded runs repeat exactly; a code change
that moves a slide by a cycle moves the ratio by ~0.001–0.003)."""
WORSE_LIMIT = 0.01
"""The acceptance: not worse than the baseline by more than this on any cell."""


@dataclass(frozen=True)
class CellChange:
    cell: str
    controller: str
    old_ratio: float
    new_ratio: float
    old_lock_s: float
    new_lock_s: float
    verdict: str
    """``better``, ``worse``, ``same``, ``new`` (not in the baseline) or ``gone`` (only in the baseline)."""

    @property
    def delta(self) -> float:
        if math.isinf(self.new_ratio) and math.isinf(self.old_ratio):
            return 0.0
        return self.new_ratio - self.old_ratio


def _ratio(row: dict[str, Any]) -> float:
    r = row.get("ratio")
    return math.inf if r is None else float(r)


def _lock(row: dict[str, Any]) -> float:
    x = row.get("wheel_lock_s")
    return math.nan if x is None else float(x)


def load_results(path: str | Path) -> dict[tuple[str, str], dict[str, Any]]:
    """The rows of a bench JSON by (cell, controller); ConfigError (exit 2) naming the file if unreadable."""
    p = Path(path)
    try:
        data = json.loads(p.read_text())
        rows = data["results"]
        return {(str(r["cell"]), str(r["controller"])): r for r in rows}
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"{p}: not a bench result file (rigctl bench antiskid --json): {exc}") from None


def compare(
    old: dict[tuple[str, str], dict[str, Any]], new: dict[tuple[str, str], dict[str, Any]]
) -> list[CellChange]:
    """Every (cell, controller) of either run with its verdict, in the new run's order then the gone ones."""
    out: list[CellChange] = []
    for key, row in new.items():
        n_ratio, n_lock = _ratio(row), _lock(row)
        base = old.get(key)
        if base is None:
            out.append(CellChange(*key, math.nan, n_ratio, math.nan, n_lock, "new"))
            continue
        o_ratio, o_lock = _ratio(base), _lock(base)
        if math.isinf(o_ratio) and math.isinf(n_ratio):
            verdict = "same"
        elif math.isinf(n_ratio) or n_ratio > o_ratio + RATIO_EPS:
            verdict = "worse"
        elif math.isinf(o_ratio) or n_ratio < o_ratio - RATIO_EPS:
            verdict = "better"
        else:
            verdict = "same"
        out.append(CellChange(*key, o_ratio, n_ratio, o_lock, n_lock, verdict))
    for key, row in old.items():
        if key not in new:
            out.append(CellChange(*key, _ratio(row), math.nan, _lock(row), math.nan, "gone"))
    return out


def changes_json(changes: list[CellChange]) -> dict[str, Any]:
    def num(x: float) -> float | None:
        return x if math.isfinite(x) else None

    counts = {v: sum(c.verdict == v for c in changes) for v in ("better", "worse", "same", "new", "gone")}
    worst = [c for c in changes if c.verdict == "worse" and c.delta > WORSE_LIMIT]
    return {
        "counts": counts,
        "worse_than_limit": [f"{c.cell} / {c.controller}" for c in worst],
        "cells": [
            {
                "cell": c.cell,
                "controller": c.controller,
                "old_ratio": num(c.old_ratio),
                "new_ratio": num(c.new_ratio),
                "delta": num(c.delta),
                "old_wheel_lock_s": num(c.old_lock_s),
                "new_wheel_lock_s": num(c.new_lock_s),
                "verdict": c.verdict,
            }
            for c in changes
        ],
    }


def format_changes(changes: list[CellChange], show_same: bool = False) -> str:
    """Plain text: one line per cell that changed (better first by gain, then worse by loss), then counts."""

    def f(x: float) -> str:
        return "∞" if math.isinf(x) else ("—" if math.isnan(x) else f"{x:.3f}")

    lines = []
    order = {"worse": 0, "better": 1, "new": 2, "gone": 3, "same": 4}
    for c in sorted(
        changes, key=lambda c: (order[c.verdict], -abs(c.delta) if math.isfinite(c.delta) else -1e9)
    ):
        if c.verdict == "same" and not show_same:
            continue
        lines.append(
            f"{c.verdict:6s} {c.cell:34s} {c.controller:18s} {f(c.old_ratio)} -> {f(c.new_ratio)}"
            f"  (Δ {f(c.delta) if math.isfinite(c.delta) else '—'}, lock {f(c.old_lock_s)} -> {f(c.new_lock_s)} s)"
        )
    counts = changes_json(changes)["counts"]
    lines.append(", ".join(f"{n} {k}" for k, n in counts.items()))
    return "\n".join(lines)
