"""Benchmark of the control loop on the simulated plant (issue 5). Prints figures; never run as a test.

  cycle_cpu_us_p50/p99   CPU (time.thread_time) per control cycle: read + estimate + watchdogs + phases +
                         anti-skid + interlocks + write (the plant's frames are built in the clock's wait, and
                         are not counted here); target p99 < 200 µs
  stack_realtime_factor  simulated seconds per CPU second of the whole stack in lockstep (loop + drivers +
                         CAN + plant, no log); target ≥ 10×
  stack_wall_factor      the same per wall second (what an engineer waits; the machine's load enters it)
  stack_with_log_factor  the same with the MCAP log written (writer thread's CPU included), CPU and wall

Usage: python bench/bench_loop.py [--manoeuvre FILE] [--repeat 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from rigctl.base.paths import configs_dir
from rigctl.config import load_rig_config
from rigctl.control import loop as loop_mod
from rigctl.control.manoeuvre import load_manoeuvre
from rigctl.control.runner import RunOptions, run_manoeuvre


def one_run(manoeuvre: Path, *, log: bool) -> dict[str, float]:
    rig = load_rig_config()
    m = load_manoeuvre(manoeuvre)
    samples: list[float] = []
    orig = loop_mod.ControlLoop.cycle

    def timed(self: loop_mod.ControlLoop, t_s: float, late: float) -> bool:
        c0 = time.thread_time()
        ok = orig(self, t_s, late)
        samples.append(time.thread_time() - c0)
        return ok

    loop_mod.ControlLoop.cycle = timed  # type: ignore[method-assign]
    try:
        with tempfile.TemporaryDirectory() as tmp:
            cpu0 = time.process_time()
            wall0 = time.perf_counter()
            res = run_manoeuvre(m, rig, RunOptions(clock="lockstep", log_dir=Path(tmp) if log else None))
            cpu = time.process_time() - cpu0
            wall = time.perf_counter() - wall0
    finally:
        loop_mod.ControlLoop.cycle = orig  # type: ignore[method-assign]
    sim_s = res.summary["cycles"] / rig.loop.rate_hz
    us = np.asarray(samples) * 1e6
    return {
        "sim_s": sim_s,
        "cpu_s": cpu,
        "factor": sim_s / cpu,
        "wall_factor": sim_s / wall,
        "cycle_p50_us": float(np.percentile(us, 50)),
        "cycle_p99_us": float(np.percentile(us, 99)),
        "cycle_max_us": float(us.max()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--manoeuvre", type=Path, default=configs_dir() / "manoeuvres" / "paper-100kmh-12t.yaml")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    runs = [one_run(args.manoeuvre, log=False) for _ in range(args.repeat)]
    logged = one_run(args.manoeuvre, log=True)
    best = max(runs, key=lambda r: r["factor"])
    out = {
        "manoeuvre": args.manoeuvre.name,
        "sim_s": best["sim_s"],
        "cycle_cpu_us_p50": min(r["cycle_p50_us"] for r in runs),
        "cycle_cpu_us_p99": min(r["cycle_p99_us"] for r in runs),
        "stack_realtime_factor_best": best["factor"],
        "stack_realtime_factor_median": float(np.median([r["factor"] for r in runs])),
        "stack_wall_factor_best": max(r["wall_factor"] for r in runs),
        "stack_with_log_factor": logged["factor"],
        "stack_with_log_wall_factor": logged["wall_factor"],
    }
    if args.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k:32s} {v:.3f}" if isinstance(v, float) else f"{k:32s} {v}")


if __name__ == "__main__":
    main()
