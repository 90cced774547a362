"""Start-up cost of the command line (issue 14). Prints figures; never run as a test.

  help_cpu_s            CPU (user + system, of the child process) of ``rigctl --help``; target < 0.3 s
  run_first_cycle_cpu_s CPU of ``rigctl run paper-100kmh-12t --clock lockstep`` from process start to the
                        first control cycle (the hardware's first read), log written; target < 0.5 s
  run_first_cycle_nolog_cpu_s  the same with --no-log
  python_cpu_s          the interpreter alone (``python -c pass``): the floor under both

Each figure is the median of ``--repeat`` fresh processes (CPU time: the machine's load hardly enters it).
Usage: python bench/bench_cli.py [--repeat 5] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"

FIRST_CYCLE = """
import os, sys, time
from rigctl.drivers import hardware
def first_read(self, *a, **k):
    sys.stdout.write(f"FIRST_CYCLE_CPU {time.process_time():.6f}\\n"); sys.stdout.flush()
    os._exit(0)
hardware.RigHardware.read = first_read
from rigctl.cli.main import main
sys.exit(main(sys.argv[1:]))
"""


def _env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("RIGCTL_")}
    env["PYTHONPATH"] = str(SRC) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def child_cpu_s(argv: list[str]) -> float:
    """User + system CPU of one child process running ``argv``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(argv, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def first_cycle_cpu_s(extra: list[str]) -> float:
    """Process CPU at the first control cycle of ``rigctl run`` (printed by the child, which then exits)."""
    with tempfile.TemporaryDirectory() as d:
        argv = [sys.executable, "-c", FIRST_CYCLE, "run", "paper-100kmh-12t", "--clock", "lockstep",
                "--json", "--log-dir", d, *extra]  # fmt: skip
        out = subprocess.run(argv, env=_env(), capture_output=True, text=True, check=False).stdout
    for line in out.splitlines():
        if line.startswith("FIRST_CYCLE_CPU "):
            return float(line.split()[1])
    raise RuntimeError(f"no first cycle reached: {out[-500:]}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    n = max(1, args.repeat)
    figures = {
        "python_cpu_s": statistics.median(child_cpu_s([sys.executable, "-c", "pass"]) for _ in range(n)),
        "help_cpu_s": statistics.median(
            child_cpu_s([sys.executable, "-m", "rigctl", "--help"]) for _ in range(n)
        ),
        "run_help_cpu_s": statistics.median(
            child_cpu_s([sys.executable, "-m", "rigctl", "run", "--help"]) for _ in range(n)
        ),
        "run_first_cycle_cpu_s": statistics.median(first_cycle_cpu_s([]) for _ in range(n)),
        "run_first_cycle_nolog_cpu_s": statistics.median(first_cycle_cpu_s(["--no-log"]) for _ in range(n)),
    }
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    targets = {"help_cpu_s": 0.3, "run_first_cycle_cpu_s": 0.5}
    for k, v in figures.items():
        target = f"  (target < {targets[k]} s)" if k in targets else ""
        print(f"{k:30s} {v:7.3f} s{target}")


if __name__ == "__main__":
    main()
