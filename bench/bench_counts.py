"""Load-independent per-cycle cost of several source trees: bytecodes and instructions (issue 10). Never a test.

Why: on a shared 2-core box the CPU-time figures of ``bench_trees.py`` move by 20 % between runs of one tree,
more than any difference looked for. Two counts do not move with the load:

- ``--opcodes`` (default): every bytecode the lockstep no-log run executes, counted with ``sys.settrace``
  (``f_trace_opcodes``), per phase and per part of the code (drivers + can, watchdog, anti-skid, loop, the
  simulated plant, ...), divided by the phase's cycles. Bit-identical for a tree on any box; it says *where*
  a tree spends more, not how long a bytecode takes (a C call counts one).
- ``--instructions``: the machine instructions of the whole process (valgrind's cachegrind, ``I refs``),
  taken at three points of one run — after 1000 cycles, at the first braking cycle, at the end — so that
  (point₂ − point₁) / cycles is the cost of a spin-up/settle/coast cycle and (end − point₂) / cycles that of a
  braking/release cycle (plus the run's end), with the interpreter's start and the imports left out.

Only what every tree since the redesign has is used (``run_manoeuvre``, ``ControlLoop.cycle``, ``seq.phase``).

Every run has ``PYTHONHASHSEED=0`` unless the variable is set: with a random seed a tree's per-phase figure
moves by up to ±9k a cycle between runs (dict/set probing and order; ``bench/README.md``, session 12), so
compare trees on one seed and look at a few (``PYTHONHASHSEED=1 python bench/bench_counts.py ...``).

Usage: python bench/bench_counts.py [--instructions] [--manoeuvre FILE] --tree e0ed4b3=/tmp/b/src --tree now=src
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

ONE_RUN = r"""
import json, os, sys
from collections import defaultdict
from pathlib import Path
from rigctl.config import load_rig_config
from rigctl.control import loop as loop_mod
from rigctl.control.manoeuvre import load_manoeuvre
from rigctl.control.runner import RunOptions, run_manoeuvre

rig, m = load_rig_config(), load_manoeuvre(Path(sys.argv[1]))
mode, out_path = sys.argv[2], sys.argv[3]
counts, cycles, phase = defaultdict(int), defaultdict(int), ["PREFLIGHT"]
orig = loop_mod.ControlLoop.cycle

def cycle(self, t_s, late):
    phase[0] = self.seq.phase.name
    n = sum(cycles.values())
    if mode == "stop:1000" and n >= 1000 or mode == "stop:BRAKE" and phase[0] == "BRAKE":
        Path(out_path).write_text(json.dumps({"cycles": n}))
        os._exit(0)  # cachegrind counts up to here
    cycles[phase[0]] += 1
    return orig(self, t_s, late)

def local(frame, event, arg):
    if event == "opcode":
        counts[(phase[0], frame.f_code.co_filename)] += 1
    return local

def tracer(frame, event, arg):
    frame.f_trace_opcodes, frame.f_trace_lines = True, False
    return local

loop_mod.ControlLoop.cycle = cycle
if mode == "opcodes":
    sys.settrace(tracer)
run_manoeuvre(m, rig, RunOptions(clock="lockstep", log_dir=None))
sys.settrace(None)
by = defaultdict(lambda: defaultdict(int))
for (ph, fn), n in counts.items():
    by[ph][fn] += n
Path(out_path).write_text(json.dumps({"cycles": sum(cycles.values()), "phase_cycles": cycles, "counts": by}))
"""


def part(filename: str) -> str:
    """The part of the code a file belongs to (the rows of the table)."""
    if filename.startswith("<rigctl"):
        return "drivers + can"  # the drivers' generated readings builders and decoders
    m = re.search(r"rigctl/(.*)\.py$", filename)
    if not m:
        return "libraries (python-can, numpy, ...)"
    mod = m.group(1)
    top = mod.split("/")[0]
    if top in ("drivers", "can"):
        return "drivers + can"
    if top in ("sim", "model"):
        return f"plant: {top}"
    if top == "control":
        return mod
    return top


def one(src: str, manoeuvre: Path, mode: str, valgrind: bool) -> dict:
    # one string-hash seed for every run: with a random one, dict and set probing (and so the count) moves a
    # little from run to run of one tree
    env = dict(os.environ, PYTHONPATH=src, PYTHONHASHSEED=os.environ.get("PYTHONHASHSEED", "0"))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out.json"
        cmd = [sys.executable, "-c", ONE_RUN, str(manoeuvre), mode, str(out)]
        if valgrind:
            cmd = ["valgrind", "--tool=cachegrind", "--cache-sim=no", "--cachegrind-out-file=/dev/null", *cmd]
        res = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
        if res.returncode != 0 or not out.exists():
            raise SystemExit(f"{src} {mode}: exit {res.returncode}\n{res.stderr[-2000:]}")
        data = json.loads(out.read_text())
        if valgrind:
            refs = re.search(r"I\s+refs:\s+([\d,]+)", res.stderr)
            if refs is None:
                raise SystemExit(f"{src} {mode}: no 'I refs' in valgrind's output\n{res.stderr[-2000:]}")
            data["instructions"] = int(refs.group(1).replace(",", ""))
        return dict(data)


def opcodes(trees: list[tuple[str, str]], manoeuvre: Path) -> None:
    runs = {label: one(src, manoeuvre, "opcodes", False) for label, src in trees}
    labels = [label for label, _ in trees]
    for ph in ("SPINUP", "SETTLE", "COAST", "BRAKE", "RELEASE"):
        rows: dict[str, list[float]] = {}
        ncyc = [runs[lb]["phase_cycles"].get(ph, 0) for lb in labels]
        if not all(ncyc):
            continue
        for i, lb in enumerate(labels):
            for fn, n in runs[lb]["counts"].get(ph, {}).items():
                rows.setdefault(part(fn), [0.0] * len(labels))[i] += n / ncyc[i]
        print(f"\n{ph} (cycles {' / '.join(map(str, ncyc))}), bytecodes per cycle: {' / '.join(labels)}")
        for name, v in sorted(rows.items(), key=lambda kv: -kv[1][-1]):
            print(f"  {name:36s} " + " ".join(f"{x:8.0f}" for x in v) + f"  {v[-1] - v[0]:+7.0f}")
        tot = [sum(v[i] for v in rows.values()) for i in range(len(labels))]
        print(
            f"  {'total':36s} "
            + " ".join(f"{x:8.0f}" for x in tot)
            + f"  {(tot[-1] / tot[0] - 1) * 100:+6.1f} %"
        )


def instructions(trees: list[tuple[str, str]], manoeuvre: Path) -> None:
    print(
        "instructions (cachegrind) per cycle: spin-up/settle/coast (cycles 1000 to the brake), braking to the end"
    )
    for label, src in trees:
        a, b, c = (one(src, manoeuvre, mode, True) for mode in ("stop:1000", "stop:BRAKE", "full"))
        pre = (b["instructions"] - a["instructions"]) / (b["cycles"] - a["cycles"])
        brake = (c["instructions"] - b["instructions"]) / (c["cycles"] - b["cycles"])
        print(
            f"  {label:12s} {pre / 1e3:7.1f} k  {brake / 1e3:7.1f} k   whole process {c['instructions'] / 1e9:.3f} G "
            f"for {c['cycles']} cycles ({c['instructions'] / c['cycles'] / 1e3:.1f} k per cycle)"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--manoeuvre", type=Path, default=ROOT / "configs" / "manoeuvres" / "paper-150kmh-12t.yaml"
    )
    ap.add_argument("--tree", action="append", default=[], metavar="LABEL=SRC", required=True)
    ap.add_argument("--instructions", action="store_true", help="cachegrind's instruction counts instead")
    args = ap.parse_args()
    trees = [(t.split("=", 1)[0], t.split("=", 1)[1]) for t in args.tree]
    (instructions if args.instructions else opcodes)(trees, args.manoeuvre)


if __name__ == "__main__":
    main()
