"""Bytecodes of each control cycle by its index modulo 10: where the 10 ms frames fall (issue 10). Never a test.

Every DBC period is a multiple of 1 ms and the loop runs at 1 kHz, so the cycle's index modulo 10 says which
frames it moves: residue 0 the drive's 10 ms frames, even residues the 2 ms valve/roller frames, and (since
the phases, ``GenMsgStartDelayTime``, docs/can.md) 3 SAFETY_ESTOP and 7 rigctl's heartbeat. A ``sys.settrace``
opcode count switched on around each ``ControlLoop.cycle`` (the plant's frame runs outside it): deterministic
for a tree on any box, so it compares trees where the CPU time of a shared 2-core box cannot. Prints the
braking cycles' mean per residue, all cycles' mean per residue, and the braking cycles' p50/p90/p99/max.

Usage: python bench/count_residues.py [--manoeuvre FILE] --tree e0ed4b3=/tmp/b/src --tree now=src
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

ONE_RUN = r"""
import sys
from collections import defaultdict
from pathlib import Path
from rigctl.config import load_rig_config
from rigctl.control import loop as loop_mod
from rigctl.control.manoeuvre import load_manoeuvre
from rigctl.control.runner import RunOptions, run_manoeuvre

rig, m = load_rig_config(), load_manoeuvre(Path(sys.argv[1]))
orig = loop_mod.ControlLoop.cycle
count, index = [0], [0]
braking, every, per = defaultdict(lambda: [0, 0]), defaultdict(lambda: [0, 0]), []

def local(frame, event, arg):
    if event == "opcode":
        count[0] += 1
    return local

def tracer(frame, event, arg):
    frame.f_trace_opcodes, frame.f_trace_lines = True, False
    return local

def cycle(self, t_s, late):
    phase = self.seq.phase.name
    count[0] = 0
    sys.settrace(tracer)
    ok = orig(self, t_s, late)
    sys.settrace(None)
    r = index[0] % 10
    index[0] += 1
    e = every[r]
    e[0] += count[0]
    e[1] += 1
    if phase == "BRAKE":
        b = braking[r]
        b[0] += count[0]
        b[1] += 1
        per.append(count[0])
    return ok

loop_mod.ControlLoop.cycle = cycle
run_manoeuvre(m, rig, RunOptions(clock="lockstep", log_dir=None))
per.sort()
print("  braking, by index mod 10:", " ".join(f"{braking[r][0] / braking[r][1]:.0f}" for r in range(10)))
print("  all cycles, by index mod 10:", " ".join(f"{every[r][0] / every[r][1]:.0f}" for r in range(10)))
n = len(per)
print(f"  braking cycles: p50 {per[n // 2]} p90 {per[int(n * 0.9)]} p99 {per[int(n * 0.99)]} max {per[-1]}")
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--manoeuvre", type=Path, default=ROOT / "configs" / "manoeuvres" / "paper-150kmh-12t.yaml"
    )
    ap.add_argument("--tree", action="append", default=[], metavar="LABEL=SRC", required=True)
    args = ap.parse_args()
    for t in args.tree:
        label, src = t.split("=", 1)
        env = dict(os.environ, PYTHONPATH=src, PYTHONHASHSEED=os.environ.get("PYTHONHASHSEED", "0"))
        out = subprocess.run(
            [sys.executable, "-c", ONE_RUN, str(args.manoeuvre)], env=env, capture_output=True, text=True
        )
        if out.returncode != 0:
            raise SystemExit(f"{label}: {out.stderr[-2000:]}")
        print(label)
        print(out.stdout, end="")


if __name__ == "__main__":
    main()
