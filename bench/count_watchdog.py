"""Instructions the watchdog spends per braking/release cycle, load-independent (issue 10, session 13). Never a test.

Records every call the loop makes to its watchdog in one lockstep run (``replay_watchdog.record``, this
tree's watchdog), then replays them on a fresh watchdog of each ``--tree LABEL=SRC`` under valgrind's
callgrind, counting only the replay of the calls from the first braking cycle on: ``--toggle-collect`` on
``functools.reduce``, which runs that replay and nothing else (the imports, the unpickling of the recorded
calls and the replay up to the brake are left out — cachegrind's difference of two whole processes moved by
±8k a cycle between runs of one tree). Every replayed result is compared with the recorded one (a mismatch
exits 1). Warm caches: the figure is the watchdog's own work, not what a cycle of the stack pays.

Usage: python bench/count_watchdog.py [--manoeuvre NAME] --tree main=/tmp/main/src --tree now=src
"""

from __future__ import annotations

import argparse
import functools
import gc
import os
import pickle
import re
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any


def replay(calls_path: str) -> None:
    """In the child: the recorded calls on a fresh watchdog of the tree on ``PYTHONPATH``."""
    from rigctl.control.watchdog import Watchdog

    with open(calls_path, "rb") as f:
        params, calls = pickle.load(f)
    gc.collect()
    gc.freeze()
    gc.disable()
    wd = Watchdog(params)
    i0 = next(i for i, c in enumerate(calls) if c[0] == "brake")
    for _, name, a, k, out in calls[:i0]:
        if getattr(wd, name)(*a, **k) != out:
            raise SystemExit("mismatch before the brake")
    rest = [(getattr(wd, name), a, k) for _, name, a, k, _ in calls[i0:]]

    def one(acc: list[Any], c: tuple[Any, tuple[Any, ...], dict[str, Any]]) -> list[Any]:
        acc.append(c[0](*c[1], **c[2]))
        return acc

    got = functools.reduce(one, rest, [])  # only this is counted (--toggle-collect=functools_reduce*)
    if got != [c[4] for c in calls[i0:]]:
        raise SystemExit("mismatch from the brake on")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--manoeuvre", default="paper-150kmh-12t")
    ap.add_argument("--tree", action="append", default=[], metavar="LABEL=SRC", required=True)
    ap.add_argument("--replay", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.replay:
        replay(a.replay)
        return
    from replay_watchdog import record  # bench/ is on sys.path when this runs as a script

    params, calls = record(a.manoeuvre, None)
    i0 = next(i for i, c in enumerate(calls) if c[0] == "brake")
    cycles = sum(1 for c in calls[i0:] if c[1] == "always")
    with tempfile.TemporaryDirectory() as tmp:
        path = str(Path(tmp) / "calls.pkl")
        with open(path, "wb") as f:
            pickle.dump((params, calls), f)
        for t in a.tree:
            label, src = t.split("=", 1)
            env = dict(os.environ, PYTHONPATH=src, PYTHONHASHSEED=os.environ.get("PYTHONHASHSEED", "0"))
            cmd = ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null"]
            cmd += [
                "--toggle-collect=functools_reduce*",
                sys.executable,
                __file__,
                "--tree",
                t,
                "--replay",
                path,
            ]
            res = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
            m = re.search(r"Collected\s*:\s*(\d+)", res.stderr)
            if res.returncode != 0 or m is None:
                raise SystemExit(f"{label}: exit {res.returncode}\n{res.stderr[-2000:]}")
            print(
                f"  {label:12s} {int(m.group(1)) / cycles / 1e3:7.1f} k instructions per braking/release cycle"
            )
    print(f"({cycles} braking/release cycles of {a.manoeuvre})")


if __name__ == "__main__":
    main()
