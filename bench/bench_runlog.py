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


def bench_throughput_and_size(
    tmp: Path, threaded: bool = True, process: bool = False, minutes: float = 1.0, name: str = "minute.mcap"
) -> dict[str, float]:
    rng = random.Random(2)
    n = int(60_000 * minutes)  # one minute at 1 kHz
    cycles = [synthetic_cycle(i, rng) for i in range(n)]
    truths = [synthetic_truth(i, rng) for i in range(n)]
    path = tmp / name
    t0_wall = time.time_ns()
    c0 = time.process_time()
    w0 = time.perf_counter()
    # fed flat out (not paced), a threaded feeder falls behind the producer: no queue limit here
    log = RunLog(path, threaded=threaded, process=process, max_queue=10**9)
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
        "feeder_cpu_us_per_message": log.feeder_cpu_s / msgs * 1e6,
        "mb_per_minute": os.path.getsize(path) / 1e6 / minutes,
        "realtime_factor": 60.0 * minutes / wall,
    }


_LEGACY = """
import json
from pathlib import Path
from mcap.records import Channel, Message, Metadata
from mcap.stream_reader import StreamReader
def legacy_read(path):
    # what read_run did before streaming: every record kept, every message decoded, then columns
    with open(path, "rb") as f:
        out = list(StreamReader(f, skip_magic=False, emit_chunks=False).records)
    channels, metadata, by_topic = {}, {}, {}
    for rec in out:
        if isinstance(rec, Message):
            ch = channels.get(rec.channel_id)
            if ch is not None:
                t, d = by_topic.setdefault(ch.topic, ([], []))
                t.append(rec.log_time)
                d.append(rec.data)
        elif isinstance(rec, Channel):
            channels.setdefault(rec.id, rec)
        elif isinstance(rec, Metadata):
            metadata[rec.name] = dict(rec.metadata)
    cols = {}
    for topic, (t, d) in by_topic.items():
        cols[topic] = reader.records_to_columns(t, [json.loads(x) for x in d])
    empty = {"log_time_ns": numpy.zeros(0, dtype=numpy.int64)}
    return reader.Run(path=Path(path), metadata=metadata, state=cols.get("/rig/state", empty), control={},
                      truth=cols.get("/sim/truth", empty), events=[], summary={}, truncated=False)
"""

_MEASURE = """
import sys, time
import numpy
from rigctl.analysis.report import build_report, dumps
from rigctl.analysis.metrics import METRIC_FIELDS
from rigctl.runlog import reader
LEGACY
def status_kb(key):
    for line in open("/proc/self/status"):
        if line.startswith(key):
            return int(line.split()[1])
    return 0
with open("/proc/self/clear_refs", "w") as f:
    f.write("5")  # reset the peak RSS (VmHWM) to the current RSS: the imports' own peak does not count
base_kb = status_kb("VmRSS:")
c0 = time.process_time()
if sys.argv[2] == "legacy":
    run = legacy_read(sys.argv[1])
else:
    run = reader.read_run(sys.argv[1], fields=METRIC_FIELDS if sys.argv[2] == "report" else None)
dumps(build_report(run))
cpu = time.process_time() - c0
print(cpu, base_kb, status_kb("VmHWM:"))
"""


def bench_report(tmp: Path, minutes: float) -> dict[str, float]:
    """``rigctl report``'s work (read the log, build the report) on a big log, each way in a fresh process:
    CPU s per MB of log, and peak memory (peak RSS, reset after the imports) above the RSS after the imports,
    per MB of log (Linux: /proc/self/clear_refs, VmHWM).
    ``report``: what ``rigctl report`` reads (only the fields the report needs); ``all``: every column;
    ``legacy``: the reader as it was (every record materialised, then decoded)."""
    import subprocess

    bench_throughput_and_size(tmp, threaded=False, process=True, minutes=minutes, name="big.mcap")
    path = tmp / "big.mcap"
    mb = os.path.getsize(path) / 1e6
    out: dict[str, float] = {"log_mb": mb}
    script = _MEASURE.replace("LEGACY", _LEGACY)
    for way in ("report", "all", "legacy"):
        res = subprocess.run(
            [sys.executable, "-c", script, str(path), way], capture_output=True, text=True, check=True
        )
        cpu, base_kb, peak_kb = (float(x) for x in res.stdout.split())
        out[f"{way}_cpu_s_per_mb"] = cpu / mb
        out[f"{way}_peak_mem_over_file"] = (peak_kb - base_kb) * 1024 / 1e6 / mb
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=5.0, help="length of the paced 1 kHz run")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--report-minutes", type=float, default=1.0, help="length of the log `report` reads")
    ap.add_argument("--only-report", action="store_true", help="only the report figures")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        results = {"report": bench_report(tmp, args.report_minutes)}
        if not args.only_report:
            results = {
                "paced_no_log": bench_control_thread(args.seconds, tmp, with_log=False),
                "paced_with_log": bench_control_thread(args.seconds, tmp, with_log=True),
                "minute": bench_throughput_and_size(tmp),
                "minute_inline": bench_throughput_and_size(tmp, threaded=False),
                "minute_process": bench_throughput_and_size(tmp, threaded=False, process=True),
                "minute_process_threaded": bench_throughput_and_size(tmp, threaded=True, process=True),
                **results,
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
