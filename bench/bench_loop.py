"""Benchmark of the control loop on the simulated plant (issues 5, 16). Prints figures; never run as a test.

  compiled_modules       how many of rigctl's modules this interpreter runs compiled (the RIGCTL_MYPYC=1
                         build, bench/README.md "Issue 16: the compiled build"; 0: pure Python)
  cycle_cpu_us_p50/p99   CPU (time.thread_time) per control cycle: read + estimate + watchdogs + phases +
                         anti-skid + interlocks + write, from the end of the clock's wait to the end of the
                         loop's on_cycle hook (the plant's frames are built in the clock's wait, and are not
                         counted here); target p99 <= 110 µs
  stack_realtime_factor  simulated seconds per CPU second of the whole stack in lockstep (loop + drivers +
                         CAN + plant, no log); the control process's CPU (time.process_time)
  log variants           the same with the MCAP log, each way in the same run (before/after side by side):
                         `log_inline_inproc` the log encoded in the loop's thread (the way before issue 16),
                         `log_process` the writer process (rigctl run's way now; `_total` adds the writer
                         process's own CPU), `log_process_truth100` with /sim/truth at 100 Hz,
                         `log_process_compiled` with the numba stepper too (rigctl[fast])
  wall factors           the same per wall second (the machine's load enters them)
  realtime_cycle_cpu_us_p50/p99  (``--realtime``) the cycle CPU of a wall-clock run (plant thread, the log's
                         feeder thread and writer process running): what the target p99 <= 110 µs is about

Usage: python bench/bench_loop.py [--manoeuvre FILE] [--repeat 3] [--realtime] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from rigctl.base.build import compiled_modules
from rigctl.base.paths import configs_dir
from rigctl.config import load_rig_config
from rigctl.control.manoeuvre import load_manoeuvre
from rigctl.control.runner import RunOptions, run_manoeuvre


def _children_cpu_s() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def one_run(
    manoeuvre: Path,
    *,
    log: bool,
    process: bool = True,
    truth_rate_hz: float | None = None,
    compiled: bool = False,
    timed: bool = False,
    clock: str = "lockstep",
) -> dict[str, float]:
    """One run in this process. Nothing of rigctl is patched (a compiled build's classes cannot be): the log's
    way and the numba stepper go through ``RunOptions`` and the environment, and a cycle is timed from the end
    of the clock's wait (lockstep: after the plant's frames) to the end of the loop's ``on_cycle`` hook."""
    rig = load_rig_config()
    m = load_manoeuvre(manoeuvre)
    samples: list[float] = []
    start = [0.0]

    def on_backend(backend: Any) -> None:
        clk = backend.clock
        if clk.lockstep:
            advance = clk._advance

            def timed_advance(t_s: float) -> None:
                advance(t_s)
                start[0] = time.thread_time()

            clk.set_advance(timed_advance)
        start[0] = time.thread_time()

    def on_cycle(_loop: Any) -> None:
        now = time.thread_time()
        samples.append(now - start[0])
        start[0] = now  # realtime: the wait costs no CPU of this thread (the clock sleeps)

    from rigctl.model.compiled import ENV_VAR as STEPPER_ENV

    env_before = os.environ.get(STEPPER_ENV)
    os.environ[STEPPER_ENV] = "1" if compiled else "0"
    try:
        with tempfile.TemporaryDirectory() as tmp:
            child0 = _children_cpu_s()
            cpu0 = time.process_time()
            wall0 = time.perf_counter()
            res = run_manoeuvre(
                m,
                rig,
                RunOptions(
                    clock=clock,  # type: ignore[arg-type]
                    log_dir=Path(tmp) if log else None,
                    truth_rate_hz=truth_rate_hz,
                    log_inline=not process,
                    on_backend=on_backend if timed else None,
                    on_cycle=on_cycle if timed else None,
                ),
            )
            cpu = time.process_time() - cpu0
            wall = time.perf_counter() - wall0
            child = _children_cpu_s() - child0
    finally:
        if env_before is None:
            os.environ.pop(STEPPER_ENV, None)
        else:
            os.environ[STEPPER_ENV] = env_before
    sim_s = res.summary["cycles"] / rig.loop.rate_hz
    out = {
        "sim_s": sim_s,
        "cpu_s": cpu,
        "factor": sim_s / cpu,
        "total_factor": sim_s / (cpu + child),
        "wall_factor": sim_s / wall,
    }
    if samples:
        us = np.asarray(samples) * 1e6
        out.update(
            cycle_p50_us=float(np.percentile(us, 50)),
            cycle_p99_us=float(np.percentile(us, 99)),
            cycle_max_us=float(us.max()),
        )
    return out


VARIANTS: dict[str, dict[str, Any]] = {
    "no_log": {"log": False},
    "log_inline_inproc": {"log": True, "process": False},
    "log_process": {"log": True},
    "log_process_truth100": {"log": True, "truth_rate_hz": 100.0},
    "log_process_compiled": {"log": True, "compiled": True},
    "no_log_compiled": {"log": False, "compiled": True},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--manoeuvre", type=Path, default=configs_dir() / "manoeuvres" / "paper-100kmh-12t.yaml")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--realtime", action="store_true", help="also the cycle CPU of one wall-clock run with the log"
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    try:
        import numba  # noqa: F401
    except ImportError:
        VARIANTS.pop("log_process_compiled")
        VARIANTS.pop("no_log_compiled")
    else:
        one_run(
            args.manoeuvre, log=False, compiled=True
        )  # compile (or load numba's cache) outside the figures
    cycles = [one_run(args.manoeuvre, log=False, timed=True) for _ in range(args.repeat)]
    runs: dict[str, list[dict[str, float]]] = {k: [] for k in VARIANTS}
    for _ in range(args.repeat):  # interleaved, so the machine's load drifts over all variants alike
        for name, kw in VARIANTS.items():
            runs[name].append(one_run(args.manoeuvre, **kw))
    out: dict[str, Any] = {
        "manoeuvre": args.manoeuvre.name,
        "compiled_modules": len(compiled_modules()),
        "sim_s": cycles[0]["sim_s"],
        "cycle_cpu_us_p50": min(r["cycle_p50_us"] for r in cycles),
        "cycle_cpu_us_p99": min(r["cycle_p99_us"] for r in cycles),
    }
    if args.realtime:
        rt = one_run(args.manoeuvre, log=True, timed=True, clock="realtime")
        out["realtime_cycle_cpu_us_p50"] = rt["cycle_p50_us"]
        out["realtime_cycle_cpu_us_p99"] = rt["cycle_p99_us"]
    for name, rs in runs.items():
        out[f"{name}_factor_best"] = max(r["factor"] for r in rs)
        out[f"{name}_factor_median"] = float(np.median([r["factor"] for r in rs]))
        if name.startswith("log_process"):
            out[f"{name}_total_factor_best"] = max(r["total_factor"] for r in rs)
        out[f"{name}_wall_factor_best"] = max(r["wall_factor"] for r in rs)
    if args.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k:40s} {v:.3f}" if isinstance(v, float) else f"{k:40s} {v}")


if __name__ == "__main__":
    main()
