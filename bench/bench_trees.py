"""The lockstep stack of several source trees side by side, round by round (issues 10, 16). Never a test.

For "no worse than before" figures: each ``--tree LABEL=SRC`` (e.g. ``git worktree add /tmp/before <commit>``,
``SRC`` = its ``src``) runs in a fresh process per round with ``PYTHONPATH=SRC``, the trees interleaved so the
machine's load drifts over all of them alike. Only what every tree since the redesign has is used
(``run_manoeuvre``, ``RunOptions(clock, log_dir)``, ``ControlLoop.cycle``), so older trees run unchanged.

  cycle_p50_us / cycle_p99_us   CPU (time.thread_time) per control cycle, no log (lowest over rounds)
  nolog_factor                  simulated s per CPU s of the control process, no log (best over rounds)
  log_factor / log_total_factor the same with the MCAP log; ``_total`` adds the log's child process, if any
  residue_p50_us                per residue of the cycle's index modulo 10 (the 10 ms frames' alignment), the
                                median CPU of those cycles (lowest over rounds, residue by residue; --residues)

Usage: python bench/bench_trees.py [--manoeuvre FILE] [--rounds 3] [--cycle-only] --tree now=src --tree before=/tmp/b/src
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]

ONE_TREE = r"""
import json, resource, sys, tempfile, time
from pathlib import Path
from rigctl.config import load_rig_config
from rigctl.control import loop as loop_mod
from rigctl.control.manoeuvre import load_manoeuvre
from rigctl.control.runner import RunOptions, run_manoeuvre

def children():
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime

def run(log, timed):
    rig, m, samples = load_rig_config(), load_manoeuvre(Path(sys.argv[1])), []
    orig = loop_mod.ControlLoop.cycle
    def cycle(self, t_s, late):
        c0 = time.thread_time()
        ok = orig(self, t_s, late)
        samples.append(time.thread_time() - c0)
        return ok
    if timed:
        loop_mod.ControlLoop.cycle = cycle
    try:
        with tempfile.TemporaryDirectory() as tmp:
            k0, c0 = children(), time.process_time()
            res = run_manoeuvre(m, rig, RunOptions(clock="lockstep", log_dir=Path(tmp) if log else None))
            cpu, kid = time.process_time() - c0, children() - k0
    finally:
        loop_mod.ControlLoop.cycle = orig
    sim_s = res.summary["cycles"] / rig.loop.rate_hz
    out = {"sim_s": sim_s, "factor": sim_s / cpu, "total_factor": sim_s / (cpu + kid)}
    if samples:
        out["residue_p50_us"] = [sorted(samples[r::10])[len(samples[r::10]) // 2] * 1e6 for r in range(10)]
        samples.sort()
        out["p50_us"] = samples[len(samples) // 2] * 1e6
        out["p99_us"] = samples[int(len(samples) * 0.99)] * 1e6
    return out

if sys.argv[2:] == ["cycle"]:
    print(json.dumps({"timed": run(False, True)}))
else:
    print(json.dumps({"timed": run(False, True), "nolog": run(False, False), "log": run(True, False)}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--manoeuvre", type=Path, default=ROOT / "configs" / "manoeuvres" / "paper-150kmh-12t.yaml"
    )
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--tree", action="append", default=[], metavar="LABEL=SRC", required=True)
    ap.add_argument("--json", action="store_true")
    ap.add_argument(
        "--cycle-only",
        action="store_true",
        help="only the timed run (the cycle CPU figures): more rounds in the same time; prints the lowest and "
        "the median over rounds",
    )
    ap.add_argument(
        "--residues", action="store_true", help="also print the per-residue (index mod 10) medians"
    )
    args = ap.parse_args()
    trees = [(t.split("=", 1)[0], t.split("=", 1)[1]) for t in args.tree]
    runs: dict[str, list[dict[str, Any]]] = {label: [] for label, _ in trees}
    for rnd in range(args.rounds):
        for label, src in trees:
            env = dict(os.environ, PYTHONPATH=src)
            cmd = [
                sys.executable,
                "-c",
                ONE_TREE,
                str(args.manoeuvre),
                *(["cycle"] if args.cycle_only else []),
            ]
            out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
            if out.returncode != 0:
                raise SystemExit(f"{label}: {out.stderr[-2000:]}")
            runs[label].append(json.loads(out.stdout.strip().splitlines()[-1]))
            if not args.json:
                print(f"round {rnd} {label} done", file=sys.stderr)
    res: dict[str, Any] = {"manoeuvre": args.manoeuvre.name, "load_avg": os.getloadavg()}
    if args.cycle_only:
        for label, rs in runs.items():
            p50 = sorted(r["timed"]["p50_us"] for r in rs)
            p99 = sorted(r["timed"]["p99_us"] for r in rs)
            res[label] = {
                "cycle_p50_us": p50[0],
                "cycle_p50_median_us": statistics.median(p50),
                "cycle_p99_us": p99[0],
                "cycle_p99_median_us": statistics.median(p99),
                "residue_p50_us": [min(r["timed"]["residue_p50_us"][i] for r in rs) for i in range(10)],
            }
        if args.json:
            print(json.dumps(res))
            return
        print(f"{args.manoeuvre.name}, {args.rounds} rounds (timed run only), load average {res['load_avg']}")
        for label, _ in trees:
            r = res[label]
            print(
                f"{label:12s} cycle p50 lowest {r['cycle_p50_us']:6.1f} median {r['cycle_p50_median_us']:6.1f} µs"
                f"  p99 lowest {r['cycle_p99_us']:6.1f} median {r['cycle_p99_median_us']:6.1f} µs"
            )
            if args.residues:
                print(f"{'':12s} by index mod 10: " + " ".join(f"{v:5.1f}" for v in r["residue_p50_us"]))
        return
    for label, rs in runs.items():
        res[label] = {
            "sim_s": rs[0]["nolog"]["sim_s"],
            "cycle_p50_us": min(r["timed"]["p50_us"] for r in rs),
            "cycle_p99_us": min(r["timed"]["p99_us"] for r in rs),
            "residue_p50_us": [min(r["timed"]["residue_p50_us"][i] for r in rs) for i in range(10)],
            "nolog_factor": max(r["nolog"]["factor"] for r in rs),
            "log_factor": max(r["log"]["factor"] for r in rs),
            "log_total_factor": max(r["log"]["total_factor"] for r in rs),
        }
    if args.json:
        print(json.dumps(res))
        return
    print(f"{args.manoeuvre.name}, {args.rounds} rounds, load average {res['load_avg']}")
    for label, _ in trees:
        r = res[label]
        print(
            f"{label:12s} cycle p50 {r['cycle_p50_us']:6.1f} µs  p99 {r['cycle_p99_us']:6.1f} µs  "
            f"no log {r['nolog_factor']:5.2f}x  log {r['log_factor']:5.2f}x / {r['log_total_factor']:5.2f}x"
            f"  ({r['sim_s']:.2f} sim s)"
        )
        if args.residues:
            print(f"{'':12s} by index mod 10: " + " ".join(f"{v:5.1f}" for v in r["residue_p50_us"]))


if __name__ == "__main__":
    main()
