"""Campaign throughput: cells per CPU-second on the local process pool and on a Dask LocalCluster, and
Dask's overhead per cell.

Each executor runs the same campaign in a fresh interpreter, which reports its own CPU time plus that of
all its (joined) child processes — the pool's workers, or the LocalCluster's worker processes — so the
figure counts everything the campaign costs the machine: interpreter and cluster start-up, pickling,
scheduling, the cells themselves. ``job_cpu_s`` is the CPU the cells took inside their workers; the rest
is the executor's overhead.

    python bench/bench_campaign.py [--plant model|stack] [--cells GLOB] [--controllers a,b] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time


def inner(args: argparse.Namespace) -> None:
    from rigctl.campaign.bench import bench_matrix
    from rigctl.campaign.campaign import cell_jobs, run_campaign
    from rigctl.cli.bench import select_cells

    cells = select_cells(bench_matrix(), args.cells)
    jobs = cell_jobs(cells, args.controllers.split(","), plant=args.plant)
    wall0 = time.perf_counter()
    executor = "pool" if args.inner in ("pool", "serial") else "dask"
    workers = 1 if args.inner == "serial" else args.workers
    res = run_campaign(jobs, executor=executor, workers=workers)
    wall = time.perf_counter() - wall0
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = {
        "executor": res.executor,
        "cells": len(jobs),
        "errors": len(res.errors),
        "wall_s": wall,
        "cpu_total_s": me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime,
        "job_cpu_s": res.cpu_s,
        "figures": {r["key"]: r["result"] for r in res.records},
    }
    print(json.dumps(out))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plant", choices=("model", "stack"), default="model")
    ap.add_argument("--cells", default="mu0.4*,mu0.07*", help="shell patterns over the matrix's cell names")
    ap.add_argument("--controllers", default="default")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--inner", choices=("serial", "pool", "dask"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.inner:
        inner(args)
        return
    out: dict[str, dict[str, float]] = {}
    figures = {}
    for ex in ("serial", "pool", "dask"):
        cmd = [sys.executable, __file__, "--inner", ex, "--plant", args.plant, "--cells", args.cells]
        cmd += ["--controllers", args.controllers, "--workers", str(args.workers)]
        r = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True, env=os.environ).stdout)
        figures[ex] = r.pop("figures")
        r["cells_per_cpu_s"] = r["cells"] / r["cpu_total_s"]
        r["overhead_cpu_s_per_cell"] = (r["cpu_total_s"] - r["job_cpu_s"]) / r["cells"]
        out[ex] = r
    n = out["pool"]["cells"]
    summary = {
        "plant": args.plant,
        "cells": n,
        "workers": args.workers,
        "identical_figures": figures["pool"] == figures["dask"] == figures["serial"],
        "dask_overhead_cpu_s_per_cell_vs_pool": (out["dask"]["cpu_total_s"] - out["pool"]["cpu_total_s"]) / n,
        "dask_overhead_wall_s_per_cell_vs_pool": (out["dask"]["wall_s"] - out["pool"]["wall_s"]) / n,
        "executors": out,
    }
    if args.json:
        print(json.dumps(summary, indent=2))
        return
    print(
        f"{n} cells ({args.plant} plant), {args.workers} workers; identical figures: {summary['identical_figures']}"
    )
    print(
        f"{'executor':8s} {'wall s':>8s} {'CPU s':>8s} {'cells/CPU-s':>12s} {'job CPU s':>10s} {'overhead CPU s/cell':>20s}"
    )
    for ex, r in out.items():
        print(
            f"{ex:8s} {r['wall_s']:8.2f} {r['cpu_total_s']:8.2f} {r['cells_per_cpu_s']:12.3f} "
            f"{r['job_cpu_s']:10.2f} {r['overhead_cpu_s_per_cell']:20.3f}"
        )
    print(
        f"Dask over pool: {summary['dask_overhead_cpu_s_per_cell_vs_pool']:+.3f} CPU s/cell, "
        f"{summary['dask_overhead_wall_s_per_cell_vs_pool']:+.3f} wall s/cell"
    )


if __name__ == "__main__":
    main()
