"""Run-log benchmark: control-thread cost per cycle, writer throughput, MB per minute of run.

    python bench/bench_runlog.py [--seconds 5] [--json]

1. Control-thread cost: a 1 kHz loop paced on absolute deadlines, logging one /rig/state, one /control record
   and six CAN frames per cycle while the writer thread runs; the CPU time of the control thread spent in
   those calls (``time.thread_time``), in µs per cycle (mean, p99), and the loop's wake-up lateness with and
   without logging (GIL contention from the writer shows up there). Target: < 20 µs per cycle.
2. Writer throughput: one minute of a 1 kHz run (per cycle one /rig/state, one /sim/truth of 24 fields, one
   /control record, six CAN frames) fed as fast as possible: messages per second, and the writer thread's own
   CPU per message (``RunLog.writer_cpu_s``, ``time.thread_time`` of that thread; target <= 5 µs).
   ``minute_inline``: the same with ``RunLog(threaded=False)`` (lockstep: written in the caller's thread).
3. File size: MB per minute of run at 1 kHz with realistic (noisy) values (compression depends on entropy).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

import can

from rigctl.runlog.writer import RunLog

FRAMES_PER_CYCLE = 6


TRUTH_FIELDS = (
    "t_s",
    "wheel_omega_radps",
    "roller_omega_radps",
    "wheel_angle_rad",
    "roller_angle_rad",
    "wheel_speed_mps",
    "roller_speed_mps",
    "creepage",
    "slide_velocity_mps",
    "mu",
    "mu0",
    "creep_force_n",
    "normal_force_n",
    "adhesion_limit_n",
    "caliper_pressure_bar",
    "pad_normal_force_n",
    "brake_force_n",
    "brake_torque_nm",
    "valve_setpoint_bar",
    "drive_torque_nm",
)


def synthetic_truth(i: int, rng: random.Random) -> dict[str, float | bool]:
    """A /sim/truth-like record: 20 noisy floats and 4 flags (the simulated plant's has 24 fields)."""
    rec: dict[str, float | bool] = {k: rng.gauss(100.0, 30.0) for k in TRUTH_FIELDS}
    rec["t_s"] = i * 1e-3
    rec.update(wheel_locked=False, brake_applied=True, drive_enabled=False, estop=False)
    return rec


def synthetic_cycle(
    i: int, rng: random.Random
) -> tuple[dict[str, float | str | bool], dict[str, float], list[can.Message]]:
    t = i * 1e-3
    v = max(0.0, 12.42 - 2.0 * t) + rng.gauss(0, 0.002)
    state: dict[str, float | str | bool] = {
        "t_s": t,
        "phase": "brake",
        "roller_speed_mps": v,
        "wheel_speed_mps": v * (1 - 0.002) + rng.gauss(0, 0.002),
        "creepage": 0.002 + rng.gauss(0, 1e-4),
        "distance_m": 12.42 * t - t * t,
        "brake_force_n": 300.0 + rng.gauss(0, 1.0),
        "pressure_cmd_bar": 4.0,
        "pressure_bar": 3.98 + rng.gauss(0, 0.01),
        "antiskid_active": False,
        "adhesion_force_n": 180.0 + rng.gauss(0, 2.0),
        "slide_velocity_mps": 0.02 + rng.gauss(0, 0.001),
    }
    control = {"reference_speed_mps": v, "slip": 0.002, "decel_mps2": 2.0 + rng.gauss(0, 0.05), "state": 1.0}
    frames = [
        can.Message(arbitration_id=0x100 + k, data=rng.randbytes(8), timestamp=t, is_extended_id=False)
        for k in range(FRAMES_PER_CYCLE)
    ]
    return state, control, frames


def bench_control_thread(seconds: float, tmp: Path, with_log: bool) -> dict[str, float]:
    rng = random.Random(1)
    n = int(seconds * 1000)
    cycles = [synthetic_cycle(i, rng) for i in range(n)]
    costs: list[float] = []
    late: list[float] = []
    t0_wall = time.time_ns()
    log = RunLog(tmp / "paced.mcap") if with_log else None
    start = time.monotonic()
    for i, (state, control, frames) in enumerate(cycles):
        deadline = start + i * 1e-3
        while (now := time.monotonic()) < deadline:
            remaining = deadline - now
            if remaining > 2e-4:
                time.sleep(remaining - 2e-4)
        late.append((time.monotonic() - deadline) * 1e6)
        if log is not None:
            t_ns = t0_wall + i * 1_000_000
            c0 = time.thread_time()
            log.state(t_ns, state)
            log.control(t_ns, "wsp", control)
            for msg in frames:
                log.frame(t_ns, msg, "rx")
            costs.append((time.thread_time() - c0) * 1e6)
    out: dict[str, float] = {
        "late_mean_us": statistics.fmean(late),
        "late_p99_us": sorted(late)[int(0.99 * len(late))],
        "late_max_us": max(late),
    }
    if log is not None:
        log.close()
        out["cpu_mean_us_per_cycle"] = statistics.fmean(costs)
        out["cpu_p99_us_per_cycle"] = sorted(costs)[int(0.99 * len(costs))]
        out["max_queue_depth"] = float(log.max_queue_depth)
    return out


def bench_throughput_and_size(tmp: Path, threaded: bool = True) -> dict[str, float]:
    rng = random.Random(2)
    n = 60_000  # one minute at 1 kHz
    cycles = [synthetic_cycle(i, rng) for i in range(n)]
    truths = [synthetic_truth(i, rng) for i in range(n)]
    path = tmp / "minute.mcap"
    t0_wall = time.time_ns()
    c0 = time.process_time()
    w0 = time.perf_counter()
    log = RunLog(path, threaded=threaded)
    for i, (state, control, frames) in enumerate(cycles):
        t_ns = t0_wall + i * 1_000_000
        log.state(t_ns, state)
        log.truth(t_ns, truths[i])
        log.control(t_ns, "wsp", control)
        for msg in frames:
            log.frame(t_ns, msg, "rx")
    log.close()
    wall = time.perf_counter() - w0
    cpu = time.process_time() - c0
    msgs = log.messages_written
    return {
        "messages": float(msgs),
        "writer_msgs_per_s": msgs / wall,
        "cpu_us_per_message": cpu / msgs * 1e6,
        "writer_cpu_us_per_message": log.writer_cpu_s / msgs * 1e6,
        "mb_per_minute": os.path.getsize(path) / 1e6,
        "realtime_factor": 60.0 / wall,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=5.0, help="length of the paced 1 kHz run")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        results = {
            "paced_no_log": bench_control_thread(args.seconds, tmp, with_log=False),
            "paced_with_log": bench_control_thread(args.seconds, tmp, with_log=True),
            "minute": bench_throughput_and_size(tmp),
            "minute_inline": bench_throughput_and_size(tmp, threaded=False),
        }
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        for section, figures in results.items():
            print(section)
            for key, value in figures.items():
                print(f"  {key:24s} {value:12.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
