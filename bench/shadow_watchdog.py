"""Shadow an older watchdog against this tree's, call for call, over fault-campaign cells (issues 10, 16).

A speed change in ``control/watchdog.py`` must not move a single verdict. This runs campaign cells on the full
stack in lockstep with the loop's :class:`~rigctl.control.watchdog.Watchdog` replaced by a pair: this tree's
(whose results the loop acts on) and the one in ``--old`` (a ``watchdog.py`` of another checkout, e.g.
``git worktree add /tmp/before <commit>``), fed the very same calls. Every call's result (the Trip, text
included) and the state others read (``p_expected_bar``, ``wheel_lock_s``, ``force_frozen_frames``) must be
equal; it prints the calls, the trips among them and every mismatch (exit 1 if any).

Usage: python bench/shadow_watchdog.py --old /tmp/before/src/rigctl/control/watchdog.py
         [--phases brake,coast] [--mu 0.07] [--cases SUBSTRING] [--jobs 2] [--quick]
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, ClassVar

from rigctl.campaign import faults
from rigctl.control import loop as loop_mod
from rigctl.control import watchdog as new_mod

WATCHED = ("p_expected_bar", "wheel_lock_s", "force_frozen_frames")


def load_module(path: Path, name: str = "rigctl_old_watchdog") -> Any:
    """Another tree's ``watchdog.py`` as a module of its own (``bench/replay_watchdog.py`` loads its too)."""
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"cannot load {path}")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


class ShadowWatchdog:
    """Both watchdogs, the same calls; the new one's results are returned."""

    old_cls: ClassVar[Any] = None
    stats: ClassVar[dict[str, Any]] = {}

    def __init__(self, p: Any) -> None:
        self.new = new_mod.Watchdog(p)
        self.old = type(self).old_cls(p)
        self.p = p
        self._diverged = False

    def _both(self, name: str, *args: Any, **kwargs: Any) -> Any:
        a = getattr(self.new, name)(*args, **kwargs)
        if kwargs.pop("skip", None) or self._diverged:
            # the safe state passes the sources already reported (``skip``; older trees do not know it): from
            # the first such call on the two differ on purpose, so the comparison of this run ends there
            self._diverged = True
            return a
        b = getattr(self.old, name)(*args, **kwargs)
        st = self.stats
        st["calls"] += 1
        if a is not None:
            st["trips"] += 1
        same = a == b and (a is None or a.text == b.text)
        for attr in WATCHED:
            x, y = getattr(self.new, attr), getattr(self.old, attr)
            if not (x == y or (x != x and y != y)):
                same = False
        if not same:
            st["mismatches"] += 1
            if len(st["examples"]) < 5:
                st["examples"].append(
                    f"{name}: new {a!r} old {b!r} "
                    + " ".join(f"{k} {getattr(self.new, k)!r}/{getattr(self.old, k)!r}" for k in WATCHED)
                )
        return a

    def always(self, *a: Any, **k: Any) -> Any:
        return self._both("always", *a, **k)

    def loop_late(self, *a: Any, **k: Any) -> Any:
        return self._both("loop_late", *a, **k)

    def armed(self, *a: Any, **k: Any) -> Any:
        return self._both("armed", *a, **k)

    def note_command(self, *a: Any, **k: Any) -> Any:
        return self._both("note_command", *a, **k)

    def set_force_noise(self, *a: Any, **k: Any) -> Any:
        return self._both("set_force_noise", *a, **k)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.new, name)


def _cell(args: tuple[str, faults.CampaignCell]) -> dict[str, Any]:
    old_path, cell = args
    ShadowWatchdog.old_cls = load_module(Path(old_path)).Watchdog
    ShadowWatchdog.stats = {"calls": 0, "trips": 0, "mismatches": 0, "examples": []}
    loop_mod.Watchdog = ShadowWatchdog  # type: ignore[misc, assignment]
    res = faults.run_cell(cell, max_cpu_s=600.0)
    return {"cell": cell.name, "verdict": faults.short_verdict(res), **ShadowWatchdog.stats}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--old", type=Path, required=True, help="the older tree's control/watchdog.py")
    ap.add_argument("--phases", default=None, help="comma-separated phases (default: all)")
    ap.add_argument("--mu", default=None, help="comma-separated μ0 (default: all)")
    ap.add_argument("--cases", default=None, help="only cases whose name contains this")
    ap.add_argument("--quick", action="store_true", help="the campaign's quick matrix")
    ap.add_argument("--jobs", type=int, default=1)
    args = ap.parse_args()
    cells = faults.campaign_matrix(quick=args.quick)
    if args.phases:
        cells = [c for c in cells if c.phase in args.phases.split(",")]
    if args.mu:
        cells = [c for c in cells if c.mu0 in {float(x) for x in args.mu.split(",")}]
    if args.cases:
        cells = [c for c in cells if args.cases in c.case.name]
    t0 = time.perf_counter()
    tot = {"calls": 0, "trips": 0, "mismatches": 0}
    jobs = [(str(args.old), c) for c in cells]
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for out in pool.map(_cell, jobs):
            for k in tot:
                tot[k] += out[k]
            flag = "MISMATCH " if out["mismatches"] else ""
            print(f"{flag}{out['cell']}: {out['calls']} calls, {out['trips']} trips — {out['verdict']}")
            for ex in out["examples"]:
                print(f"    {ex}")
    print(
        f"{len(cells)} cells, {tot['calls']} calls, {tot['trips']} trips, {tot['mismatches']} mismatches "
        f"({time.perf_counter() - t0:.0f} s)"
    )
    if tot["mismatches"]:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
