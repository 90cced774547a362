"""``rigctl.testing``: run manoeuvres and bench cells from pytest, with assertions that say what went wrong.

For a team that keeps its anti-skid controller in its own repository and tests it in CI against the
simulated plant (``docs/testing.md``). Everything runs in-process in lockstep: deterministic (same inputs and
seed, same numbers), as fast as the CPU allows, no bus, no wall clock.

* :func:`run_lockstep` — one manoeuvre + scenario → :class:`RunOutcome` (the summary ``rigctl run --json``
  prints, the ``/rig/state`` columns as numpy arrays, the MCAP log when asked for);
* :func:`bench_cells`, :func:`parametrize_cells` — the bench's cells, to parametrise a test over;
* :func:`run_cell` — one cell × controller, judged like ``rigctl bench antiskid``;
* :func:`assert_cell_passes`, :func:`assert_run_ok`, :func:`assert_no_wheel_lock`, :func:`assert_stops_within`
  — failures name the cell, the ratio, the lock time, the cause and a plot of the run.

The pytest plugin (``rigctl.testing.plugin``, registered through the ``pytest11`` entry point) adds the
fixtures ``rigctl_run``, ``rigctl_cell``, ``rigctl_plot_dir`` and ``rigctl_rig`` and the option
``--rigctl-plots DIR``.
"""

from __future__ import annotations

from rigctl.testing.assertions import (
    RigctlAssertionError,
    assert_cell_passes,
    assert_no_wheel_lock,
    assert_run_ok,
    assert_stops_within,
)
from rigctl.testing.runs import (
    CellOutcome,
    RunOutcome,
    bench_cells,
    cell_id,
    parametrize_cells,
    run_cell,
    run_lockstep,
)

__all__ = [
    "CellOutcome",
    "RigctlAssertionError",
    "RunOutcome",
    "assert_cell_passes",
    "assert_no_wheel_lock",
    "assert_run_ok",
    "assert_stops_within",
    "bench_cells",
    "cell_id",
    "parametrize_cells",
    "run_cell",
    "run_lockstep",
]
