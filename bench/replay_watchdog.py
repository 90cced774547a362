"""The watchdog's per-cycle CPU on recorded calls, this tree's against other watchdog modules (issues 10, 16).

Records every call the loop makes to its :class:`~rigctl.control.watchdog.Watchdog` in one lockstep run
(``always``, ``loop_late``, ``armed``, ``note_command``, ``set_force_noise``, with their arguments and the
loop's phase), then replays them on a fresh watchdog of each module given (this tree's and any ``--old
LABEL=PATH`` of a ``watchdog.py``), rounds interleaved, thread time per cycle by phase (lowest of the rounds). Every replay's results are compared with the recorded ones (Trip text included): a mismatch exits 1.
Warm caches (the replay does nothing else), so the figures are below what a cycle of the stack pays.

Usage: python bench/replay_watchdog.py [--manoeuvre NAME] [--scenario NAME] [--rounds 5] [--old LABEL=PATH]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from rigctl.config import load_rig_config
from rigctl.control import loop as loop_mod
from rigctl.control import watchdog as new_mod
from rigctl.control.manoeuvre import load_manoeuvre
from rigctl.control.runner import RunOptions, run_manoeuvre
from shadow_watchdog import load_module  # bench/ is on sys.path when this runs as a script

ROOT = Path(__file__).resolve().parents[1]
CALLS = ("always", "loop_late", "armed", "note_command", "set_force_noise")


def record(
    manoeuvre: str, scenario: str | None
) -> tuple[Any, list[tuple[str, str, tuple[Any, ...], dict[str, Any], Any]]]:
    calls: list[tuple[str, str, tuple[Any, ...], dict[str, Any], Any]] = []
    params: list[Any] = []
    phase = ["?"]
    orig_cls = loop_mod.Watchdog

    class Recorder(orig_cls):  # type: ignore[misc, valid-type]
        def __init__(self, p: Any) -> None:
            super().__init__(p)
            params.append(p)

    def rec(name: str) -> None:
        orig = getattr(orig_cls, name)

        def f(self: Any, *a: Any, **k: Any) -> Any:
            out = orig(self, *a, **k)
            calls.append((phase[0], name, a, dict(k), out))
            return out

        setattr(Recorder, name, f)

    for n in CALLS:
        rec(n)
    orig_cycle = loop_mod.ControlLoop.cycle

    def cycle(self: Any, t_s: float, late: float) -> bool:
        phase[0] = self.seq.phase.value
        return bool(orig_cycle(self, t_s, late))

    loop_mod.Watchdog = Recorder  # type: ignore[misc]
    loop_mod.ControlLoop.cycle = cycle  # type: ignore[method-assign]
    try:
        rig = load_rig_config()
        m = load_manoeuvre(ROOT / "configs" / "manoeuvres" / f"{manoeuvre}.yaml")
        opts = RunOptions(clock="lockstep", log_dir=None)
        if scenario:
            from rigctl.sim.scenario import load_scenario

            opts = RunOptions(clock="lockstep", log_dir=None, scenario=load_scenario(scenario))
        run_manoeuvre(m, rig, opts)
    finally:
        loop_mod.Watchdog = orig_cls  # type: ignore[misc]
        loop_mod.ControlLoop.cycle = orig_cycle  # type: ignore[method-assign]
    return params[0], calls


def _segments(calls: list[Any]) -> list[tuple[str, list[Any]]]:
    """The calls cut into runs of one phase (each timed as a whole: no timer call per watchdog call)."""
    segs: list[tuple[str, list[Any]]] = []
    for c in calls:
        if not segs or segs[-1][0] != c[0]:
            segs.append((c[0], []))
        segs[-1][1].append(c)
    return segs


def replay(mod: Any, p: Any, segs: list[tuple[str, list[Any]]]) -> tuple[dict[str, float], int]:
    wd = mod.Watchdog(p)
    tt = time.thread_time
    per: dict[str, float] = {}
    outs: list[Any] = []
    for phase, seg in segs:
        bound = [(getattr(wd, name), a, k) for _, name, a, k, _ in seg]
        c0 = tt()
        outs.extend([fn(*a, **k) for fn, a, k in bound])
        per[phase] = per.get(phase, 0.0) + tt() - c0
    bad = sum(
        1 for (_, _, _, _, out), res in zip((c for _, s in segs for c in s), outs, strict=True) if res != out
    )
    return per, bad


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--manoeuvre", default="paper-150kmh-12t")
    ap.add_argument("--scenario")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--old", action="append", default=[], metavar="LABEL=PATH")
    a = ap.parse_args()
    p, calls = record(a.manoeuvre, a.scenario)
    cycles: dict[str, int] = {}
    for phase, name, *_ in calls:
        if name == "always":
            cycles[phase] = cycles.get(phase, 0) + 1
    mods = [("now", new_mod)] + [
        (lab, load_module(Path(path), f"rigctl_wd_{lab}")) for lab, path in (o.split("=", 1) for o in a.old)
    ]
    segs = _segments(calls)
    res: dict[str, list[dict[str, float]]] = {lab: [] for lab, _ in mods}
    bad_total = 0
    for _ in range(a.rounds):
        for lab, mod in mods:
            per, bad = replay(mod, p, segs)
            res[lab].append(per)
            bad_total += bad
            if bad:
                print(f"{lab}: {bad} results differ from the recording", file=sys.stderr)
    phases = sorted(cycles, key=lambda ph: -cycles[ph])
    print(f"{a.manoeuvre}: {len(calls)} calls, cycles {cycles}; µs per cycle, lowest of {a.rounds} rounds")
    print(f"{'':8s}" + "".join(f"{ph:>10s}" for ph in phases) + f"{'all':>10s}")
    for lab, rounds in res.items():
        row = [min(r.get(ph, 0.0) for r in rounds) / cycles[ph] * 1e6 for ph in phases]
        allc = min(sum(r.values()) for r in rounds) / sum(cycles.values()) * 1e6
        print(f"{lab:8s}" + "".join(f"{x:10.2f}" for x in row) + f"{allc:10.2f}")
    raise SystemExit(1 if bad_total else 0)


if __name__ == "__main__":
    main()
