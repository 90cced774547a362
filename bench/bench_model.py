"""Benchmark of the physical model (never run as a test): prints CPU figures, asserts nothing.

* ``paper_s``: wall seconds of the full ``rigctl paper`` computation (all six tables, thresholds included);
  ``table3_s``: Table 3 alone (target < 3 s).
* ``frame_cpu_us``: CPU microseconds (``time.process_time``) per 1 ms real-time frame of the stepper, in a
  braking manoeuvre driven through the valve (what the simulated plant runs), mean over the run and the
  slowest of 5 repetitions; target < 50 µs, aim ≤ 25 µs (the plant must run ≥ 20× real time with CAN).
* ``offline_ms``: one offline (LSODA) braking manoeuvre.

Usage: ``python bench/bench_model.py [--json] [--repeat N]``
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from rigctl.model.friction import make_law
from rigctl.model.offline import simulate_brake
from rigctl.model.paper import reproduce
from rigctl.model.params import PlantParams
from rigctl.model.plant import PlantInputs
from rigctl.model.stepper import RealtimeStepper


def bench_frames(params: PlantParams, substeps: int | None, frames: int = 8000) -> float:
    """CPU µs per frame: 100 km/h, 6 bar ramped in 1 s through the valve, until stop or ``frames``."""
    st = RealtimeStepper(params, 96.0, make_law("fingberg", 0.4), frame_s=1e-3, substeps=substeps)
    st.reset(12.42)
    inputs = PlantInputs()
    n = 0
    t0 = time.process_time()
    for i in range(frames):
        inputs.pressure_cmd_bar = 6.0 * min(i * 1e-3, 1.0)
        st.step(inputs)
        n += 1
    return (time.process_time() - t0) / n * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    p = PlantParams()
    reproduce(p, [4])  # warm imports and caches
    paper = []
    t3 = []
    for _ in range(max(1, args.repeat // 2)):
        t0 = time.perf_counter()
        reproduce(p)
        paper.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        reproduce(p, [3])
        t3.append(time.perf_counter() - t0)
    frame = {s: [bench_frames(p, s) for _ in range(args.repeat)] for s in (1, 2, 4, 8)}
    off = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        simulate_brake(p, 96.0, make_law("fingberg", 0.4), 12.42, torque_nm=32.0)
        off.append((time.perf_counter() - t0) * 1e3)
    out = {
        "paper_s": min(paper),
        "table3_s": min(t3),
        "frame_cpu_us": {
            f"substeps_{s}": {"mean": statistics.mean(v), "max": max(v)} for s, v in frame.items()
        },
        "offline_ms": min(off),
    }
    if args.json:
        print(json.dumps(out))
        return
    print(
        f"rigctl paper (all tables): {out['paper_s']:.2f} s   Table 3 alone: {out['table3_s']:.2f} s (target < 3 s)"
    )
    for s, v in frame.items():
        print(
            f"stepper, {s} substeps: {statistics.mean(v):5.1f} µs CPU per 1 ms frame (worst of {len(v)}: {max(v):.1f})"
        )
    print(f"offline braking manoeuvre (LSODA): {out['offline_ms']:.1f} ms")


if __name__ == "__main__":
    main()
