"""Assertions whose failure message is the diagnosis: which cell or run, which rule, the figures, a plot.

A CI log is read by someone who did not write the test; ``assert result.passed`` tells them nothing. These
raise :class:`RigctlAssertionError` (an ``AssertionError``) with every figure needed to judge the failure
and the path of a PNG of the run (written only when the assertion fails).
"""

from __future__ import annotations

import re
import tempfile
from pathlib import Path
from typing import Any

from rigctl.campaign.results import cell_failures, describe_failure
from rigctl.testing.runs import CellOutcome, RunOutcome


class RigctlAssertionError(AssertionError):
    """A rigctl assertion failed; ``plot`` is the PNG of the run (or None)."""

    def __init__(self, message: str, plot: Path | None = None) -> None:
        super().__init__(message)
        self.plot = plot


def _plot_path(plot_dir: str | Path | None, label: str) -> Path:
    d = Path(plot_dir) if plot_dir is not None else Path(tempfile.mkdtemp(prefix="rigctl-plots-"))
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", label).strip("_") or "run"
    return d / f"{safe}.png"


def _try_plot(obj: CellOutcome | RunOutcome, path: Path) -> Path | str:
    try:
        return obj.plot(path)
    except Exception as exc:  # the figures are the failure; a plot that cannot be drawn must not hide them
        return f"(no plot: {exc!r})"


def assert_cell_passes(
    outcome: CellOutcome,
    *,
    ratio_limit: float | None = None,
    lock_limit_s: float | None = None,
    plot_dir: str | Path | None = None,
) -> None:
    """The cell meets the bench's acceptance (default limits: ``rigctl.campaign.bench.RATIO_LIMIT``, 1.10
    × the ideal stop distance, and ``LOCK_LIMIT_S``, 0.1 s of wheel lock), or stricter/looser ones given."""
    r = outcome.result
    if not cell_failures(r, ratio_limit, lock_limit_s):
        return
    path = _plot_path(plot_dir, f"{r.cell}-{r.controller}")
    plot = _try_plot(outcome, path)
    raise RigctlAssertionError(
        describe_failure(r, ratio_limit, lock_limit_s, plot=plot), plot if isinstance(plot, Path) else None
    )


def _run_context(outcome: RunOutcome) -> list[str]:
    s = outcome.summary
    lines = [
        f"  result {s.get('result')!r}, cause {s.get('cause')!r}, phase at end {s.get('phase')!r}, "
        f"trip at {s.get('trip_t_s')} s",
        f"  stop {s.get('s_stop_m')} m in {s.get('t_stop_s')} s, wheel lock {s.get('wheel_lock_s')} s, "
        f"peak creepage {s.get('max_creepage')}",
        f"  interlocks {s.get('interlocks')}",
    ]
    if outcome.log_path is not None:
        lines.append(f"  log: {outcome.log_path}")
    return lines


def _fail(outcome: RunOutcome, head: str, plot_dir: str | Path | None) -> None:
    path = _plot_path(plot_dir, outcome.manoeuvre.name + "-" + str(outcome.summary.get("controller")))
    plot = _try_plot(outcome, path)
    msg = "\n".join([f"{outcome.label}: {head}", *_run_context(outcome), f"  plot: {plot}"])
    raise RigctlAssertionError(msg, plot if isinstance(plot, Path) else None)


def assert_run_ok(outcome: RunOutcome, *, plot_dir: str | Path | None = None) -> None:
    """The run ended ``ok`` (no safe state, not aborted)."""
    if outcome.result != "ok":
        _fail(outcome, f"run ended {outcome.result!r}: {outcome.cause}", plot_dir)


def assert_no_wheel_lock(
    outcome: RunOutcome, max_s: float = 0.0, *, plot_dir: str | Path | None = None
) -> None:
    """The wheel spent at most ``max_s`` locked (below 10 % of the roller speed, roller above 0.5 m/s)."""
    lock = _num(outcome.summary.get("wheel_lock_s"))
    if lock > max_s:
        _fail(outcome, f"wheel locked {lock:.3f} s > {max_s:.3f} s", plot_dir)


def assert_stops_within(
    outcome: RunOutcome, max_distance_m: float, *, plot_dir: str | Path | None = None
) -> None:
    """The roller stopped within ``max_distance_m`` of brake application (rig scale)."""
    s = outcome.summary.get("s_stop_m")
    if s is None or _num(s) > max_distance_m:
        got = "no stop" if s is None else f"{_num(s):.2f} m"
        _fail(outcome, f"stop distance {got} > {max_distance_m:.2f} m", plot_dir)


def _num(x: Any) -> float:
    return float("nan") if x is None else float(x)
