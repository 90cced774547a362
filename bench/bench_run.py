"""A whole ``rigctl run`` process in lockstep, CPU-timed, optionally against other source trees (issue 16).

  process_factor   simulated seconds per CPU second of the whole process: interpreter start, imports, config,
                   the run, the summary, and the log's writer process (``RUSAGE_CHILDREN`` of a fresh
                   ``python -m rigctl run MANOEUVRE --clock lockstep --json``); target >= 10 (150 km/h)
  nolog_factor     the same with ``--no-log``

Each ``--tree LABEL=SRC`` runs with ``PYTHONPATH=SRC`` (e.g. a checkout of the commit before a change), each
``--python LABEL=EXE`` with that interpreter and no ``PYTHONPATH`` (e.g. a venv holding the compiled build,
``RIGCTL_MYPYC=1 pip install .``), the
variants interleaved round by round so that the machine's load drifts over all of them alike. CPU time, not
wall time: on a shared box only CPU time says anything. Prints best and median per tree and variant.

Usage: python bench/bench_run.py [--manoeuvre FILE] [--repeat 3] [--tree LABEL=SRC ...] [--python LABEL=EXE ...]
       [--json]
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
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def _children_cpu_s() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def one_process(
    src: Path | None, manoeuvre: Path, *, log: bool, python: str = sys.executable
) -> dict[str, float]:
    """One fresh ``rigctl run`` process; its CPU (and its children's) per simulated second. ``src`` None: the
    rigctl that ``python`` imports without a ``PYTHONPATH`` (an installed build)."""
    with tempfile.TemporaryDirectory() as tmp:
        args = [python, "-m", "rigctl", "run", str(manoeuvre), "--clock", "lockstep", "--json"]
        args += ["--log-dir", tmp] if log else ["--no-log"]
        env = dict(os.environ, PYTHONPATH=str(src))
        if src is None:
            env.pop("PYTHONPATH")
        cpu0 = _children_cpu_s()
        out = subprocess.run(args, env=env, cwd=tmp, capture_output=True, text=True, check=False)
        cpu = _children_cpu_s() - cpu0
    if out.returncode != 0:
        raise SystemExit(f"rigctl run failed ({out.returncode}): {out.stderr[-2000:]}")
    summary = json.loads(out.stdout)
    sim_s = summary["cycles"] / 1000.0
    return {"sim_s": sim_s, "cpu_s": cpu, "factor": sim_s / cpu, "t_stop_s": summary["t_stop_s"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--manoeuvre", type=Path, default=ROOT / "configs" / "manoeuvres" / "paper-150kmh-12t.yaml"
    )
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--tree", action="append", default=[], metavar="LABEL=SRC")
    ap.add_argument("--python", action="append", default=[], metavar="LABEL=EXE")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    trees: list[tuple[str, Path | None, str]] = [("this", ROOT / "src", sys.executable)]
    trees += [(t.split("=", 1)[0], Path(t.split("=", 1)[1]), sys.executable) for t in args.tree]
    trees += [(t.split("=", 1)[0], None, t.split("=", 1)[1]) for t in args.python]
    runs: dict[str, list[dict[str, float]]] = {}
    for _ in range(args.repeat):
        for label, src, python in trees:
            for log in (True, False):
                key = f"{label}_{'process' if log else 'nolog'}"
                runs.setdefault(key, []).append(one_process(src, args.manoeuvre, log=log, python=python))
    out: dict[str, Any] = {"manoeuvre": args.manoeuvre.name}
    for key, rs in runs.items():
        f = [r["factor"] for r in rs]
        out[f"{key}_factor_best"] = max(f)
        out[f"{key}_factor_median"] = statistics.median(f)
        out[f"{key}_cpu_s_best"] = min(r["cpu_s"] for r in rs)
        out[f"{key}_t_stop_s"] = rs[0]["t_stop_s"]
    if args.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k:36s} {v:.3f}" if isinstance(v, float) else f"{k:36s} {v}")


if __name__ == "__main__":
    main()
