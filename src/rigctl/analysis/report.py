"""A run's report from its log: the run summary recomputed from ``/rig/state``, plus adhesion utilisation.

The keys are those of ``rigctl run --json`` (the runner's summary, metadata ``summary``), with the metric keys
recomputed by ``rigctl.analysis.metrics.compute_summary`` from the logged samples, so on a complete log the
report equals the run's summary exactly. ``overruns`` and ``log`` come from the runner's summary; a log cut
short by a crash has none, and then ``overruns`` is null and ``log`` is the file read.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from rigctl.analysis.metrics import SUMMARY_KEYS, adhesion_utilisation, compute_summary
from rigctl.runlog.reader import Run

REPORT_KEYS = (*SUMMARY_KEYS, "overruns", "log")


def build_report(run: Run) -> dict[str, Any]:
    """The report dict: the runner's summary keys, metrics recomputed, ``adhesion_utilisation`` where the
    log has ``/sim/truth``."""
    out: dict[str, Any] = {key: None for key in REPORT_KEYS}
    out.update(run.summary)
    if "log" not in run.summary:
        out["log"] = str(run.path)
    if len(run.state.get("log_time_ns", ())):
        out.update(compute_summary(run.state, _nominal_v0_mps(run)))
    if len(run.truth.get("log_time_ns", ())):
        out["adhesion_utilisation"] = adhesion_utilisation(run.state, run.truth)
    return out


def _nominal_v0_mps(run: Run) -> float | None:
    """The manoeuvre's nominal V0 (rig scale) from the run metadata, for ``s_stop_norm_m``; None if absent."""
    text = run.metadata.get("run", {}).get("v0_mps")
    try:
        v0 = float(text) if text is not None else math.nan
    except ValueError:
        return None
    return v0 if math.isfinite(v0) and v0 > 0 else None


def jsonable(value: Any) -> Any:
    """NaN and ±inf to None (JSON has no NaN), numpy scalars to Python numbers, recursively."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def dumps(value: Any) -> str:
    return json.dumps(jsonable(value), indent=2, allow_nan=False)


def write_state_csv(run: Run, path: Path) -> None:
    """``/rig/state`` as CSV, one row per control cycle, ``log_time_ns`` first; floats written exactly."""
    cols = run.state
    names = list(cols)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(names)
        n = len(cols.get("log_time_ns", ()))
        arrays = [cols[k].tolist() for k in names]
        for i in range(n):
            writer.writerow([a[i] for a in arrays])


def flat_rows(report: dict[str, Any]) -> dict[str, Any]:
    """The report's rows for a table: a nested record (the loop's timing, the interlocks' counts) as one
    row per field, ``loop.cycles``, rather than a dict's repr wrapped over several lines of one cell."""
    rows: dict[str, Any] = {}
    for key, value in report.items():
        if isinstance(value, dict) and value:
            for sub, sub_value in flat_rows(value).items():
                rows[f"{key}.{sub}"] = sub_value
        else:
            rows[key] = value
    return rows


def format_value(value: Any) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)
