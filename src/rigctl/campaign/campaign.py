"""Campaigns: any list of jobs — bench cell × controller (× seed), or manoeuvre × scenario × controller × seed —
run on an executor (``executors.py``), streamed back per job, written incrementally, resumable.

Why a JSON-lines stream: each finished job is one line, flushed at once, so a campaign killed at any moment
has every finished job on disk (a half-written last line is ignored), and ``resume=True`` runs only the jobs
without an ``ok`` line. A job is identified by its key (kind, plant, cell or files, controller, seed), so a
resumed campaign may also grow (more cells, another controller): only what is missing runs.

Logs of failed jobs are kept: with ``logs_dir`` a full-stack cell writes its MCAP log there as it runs (in the
worker's thread: ``RunOptions.log_inline``), and a cell that passes deletes it. Why not run only the failing
cells again with a log: in the anti-skid bench ~45 % of the cells fail on purpose (``none`` and ``wsp`` on low
adhesion), and a second run with the log costs 1.6 runs, while the log written in the first run costs ~0.3
(``bench/README.md``, "Issue 16: bench workers"). A manoeuvre job always logs, and its log is deleted when
the run ends ``ok``.

Records (one JSON object per line): ``key``, ``kind`` (``cell``/``run``), ``status`` (``ok``/``error``),
``pass``, ``result`` (the cell's figures, or the run summary's scalars; non-finite numbers as ``null``),
``cpu_s`` and ``wall_s`` of the job in its worker, ``worker`` (host:pid), ``log``, ``error``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import socket
import time
import traceback
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rigctl.base.errors import ConfigError
from rigctl.campaign.bench import BenchCell, CellResult
from rigctl.campaign.executors import make_executor


@dataclass(frozen=True)
class CellJob:
    """One bench cell with one controller on one plant (``stack`` or ``model``)."""

    cell: BenchCell
    controller: str
    plant: str = "stack"
    seed: int = 0

    @property
    def key(self) -> str:
        return f"cell|{self.plant}|{self.cell.name}|{self.controller}|seed={self.seed}"


@dataclass(frozen=True)
class RunJob:
    """One manoeuvre file on the simulated plant under a scenario file (None: dry rail) in lockstep."""

    manoeuvre: str
    scenario: str | None = None
    controller: str | None = None
    """Override the manoeuvre's anti-skid controller (any spec; None = the manoeuvre's own)."""
    seed: int = 0

    @property
    def key(self) -> str:
        return f"run|{self.manoeuvre}|{self.scenario or 'dry'}|{self.controller or '-'}|seed={self.seed}"


Job = CellJob | RunJob


def cell_jobs(
    cells: Iterable[BenchCell], controllers: Iterable[str], plant: str = "stack", seeds: Iterable[int] = (0,)
) -> list[CellJob]:
    """cells × controllers × seeds, in that order (the bench's job order)."""
    ctrls, sds = list(controllers), list(seeds)
    return [CellJob(c, k, plant, s) for c in cells for k in ctrls for s in sds]


def run_jobs(
    manoeuvres: Iterable[str | Path],
    scenarios: Iterable[str | Path | None] = (None,),
    controllers: Iterable[str | None] = (None,),
    seeds: Iterable[int] = (0,),
) -> list[RunJob]:
    """manoeuvre × scenario × controller × seed, in that order."""
    scs, ks, sds = list(scenarios), list(controllers), list(seeds)
    return [
        RunJob(str(m), None if sc is None else str(sc), k, s)
        for m in manoeuvres
        for sc in scs
        for k in ks
        for s in sds
    ]


# ------------------------------------------------------------------------------------------- worker side


def _finite(d: Mapping[str, Any]) -> dict[str, Any]:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def _seeded(cell: BenchCell, seed: int) -> BenchCell:
    if seed == 0:
        return cell
    if "seed" not in {f.name for f in dataclasses.fields(cell)}:
        raise ConfigError("bench cells of this rigctl take no seed: use seed 0")
    return dataclasses.replace(cell, seed=seed)  # type: ignore[call-arg,unused-ignore]


def _safe_name(key: str) -> str:
    import re

    return re.sub(r"[^A-Za-z0-9._=-]+", "_", key).strip("_")


def _newest_log(out: Path) -> str | None:
    logs = sorted(out.glob("*.mcap"))
    return str(logs[-1]) if logs else None


def _execute_cell(job: CellJob, logs_dir: str | None, rec: dict[str, Any]) -> None:
    from rigctl.campaign.bench import run_cell

    cell = _seeded(job.cell, job.seed)
    out = Path(logs_dir) / _safe_name(job.key) if logs_dir and job.plant == "stack" else None
    try:
        r = run_cell(cell, job.controller, job.plant, log_dir=out)
    except Exception:
        rec.update(status="error", error=traceback.format_exc(limit=20))
        if out is not None:  # the runner finished the log before re-raising
            rec["log"] = _newest_log(out)
        return
    d = dataclasses.asdict(r)
    rec.update(status="ok", result=_finite(d), **{"pass": r.passed})
    if out is not None:
        if r.passed:
            shutil.rmtree(out, ignore_errors=True)  # only the logs of failed cells are kept
        else:
            rec["log"] = _newest_log(out)


def _execute_run(job: RunJob, logs_dir: str | None, rec: dict[str, Any]) -> None:
    from rigctl.config import load_rig_config
    from rigctl.control.manoeuvre import load_manoeuvre
    from rigctl.control.runner import RunOptions, run_manoeuvre
    from rigctl.sim.scenario import load_scenario

    out = Path(logs_dir) / _safe_name(job.key) if logs_dir else None
    try:
        m = load_manoeuvre(job.manoeuvre)
        sc = load_scenario(job.scenario)
        res = run_manoeuvre(
            m,
            load_rig_config(),
            RunOptions(
                backend="sim",
                clock="lockstep",
                scenario=sc,
                scenario_path=Path(job.scenario) if job.scenario else None,
                controller=job.controller,
                seed=job.seed,
                log_dir=out,
            ),
        )
    except Exception:
        rec.update(status="error", error=traceback.format_exc(limit=20))
        if out is not None:
            logs = sorted(out.glob("*.mcap"))
            rec["log"] = str(logs[-1]) if logs else None
        return
    scalars = {k: v for k, v in res.summary.items() if v is None or isinstance(v, bool | int | float | str)}
    ok = res.summary.get("result") == "ok"
    rec.update(status="ok", result=_finite(scalars), **{"pass": ok})
    if ok and out is not None:
        shutil.rmtree(out, ignore_errors=True)  # only the logs of failed runs are kept
        rec["result"]["log"] = None  # (the summary named it: a record must not point at a deleted file)
    elif res.log_path is not None:
        rec["log"] = str(res.log_path)


def _record(job: Job, error: str | None) -> dict[str, Any]:
    """A job's record before it has a result (an ``error`` until it gets one), with the job's identity: the
    same fields whether the job failed inside its worker or the worker itself died."""
    rec: dict[str, Any] = {
        "key": job.key,
        "kind": "cell" if isinstance(job, CellJob) else "run",
        "status": "error",
        "pass": None,
        "result": None,
        "log": None,
        "error": error,
    }
    if isinstance(job, CellJob):
        rec.update(cell=job.cell.name, controller=job.controller, plant=job.plant, seed=job.seed)
    else:
        rec.update(manoeuvre=job.manoeuvre, scenario=job.scenario, controller=job.controller, seed=job.seed)
    return rec


def execute(task: tuple[Job, str | None]) -> dict[str, Any]:
    """Run one job where it lands (a pool or Dask worker, or this process); never raises: a crash is an
    ``error`` record carrying the traceback."""
    job, logs_dir = task
    rec = _record(job, None)
    rec["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    cpu0, wall0 = time.process_time(), time.perf_counter()
    try:
        if isinstance(job, CellJob):
            _execute_cell(job, logs_dir, rec)
        else:
            _execute_run(job, logs_dir, rec)
    except Exception:
        rec.update(status="error", error=traceback.format_exc(limit=20))
    rec["cpu_s"] = time.process_time() - cpu0
    rec["wall_s"] = time.perf_counter() - wall0
    return rec


# --------------------------------------------------------------------------------------------- the stream


def read_records(path: str | Path) -> list[dict[str, Any]]:
    """Every complete record of a JSONL stream (a line cut short by a kill is skipped)."""
    p = Path(path)
    if not p.is_file():
        return []
    out = []
    with p.open(encoding="utf-8") as f:
        for line in f:
            line = line.strip()
            if not line:
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(rec, dict) and "key" in rec:
                out.append(rec)
    return out


def cell_result(rec: Mapping[str, Any]) -> CellResult:
    """A cell record's figures as the bench's ``CellResult`` (``null`` → NaN, or ∞ for the ratio)."""
    d = dict(rec["result"])
    names = {f.name: f for f in dataclasses.fields(CellResult)}
    kw: dict[str, Any] = {}
    for k, v in d.items():
        if k not in names:
            continue
        if v is None and k != "extra":
            v = math.inf if k == "ratio" else math.nan
        kw[k] = v
    return CellResult(**kw)


@dataclass
class CampaignResult:
    jobs: list[Job]
    records: list[dict[str, Any]]
    """One per job, in job order."""
    ran: int
    """Jobs run by this call (the rest came from the stream being resumed)."""
    resumed: int
    executor: str
    results_path: Path | None = None
    cpu_s: float = 0.0
    """Σ of the jobs' CPU seconds in their workers."""
    wall_s: float = 0.0
    errors: list[dict[str, Any]] = field(default_factory=list)

    def cell_results(self) -> list[CellResult]:
        """The figures of every cell job that ran to the end, in job order."""
        return [cell_result(r) for r in self.records if r["kind"] == "cell" and r["status"] == "ok"]


def run_campaign(
    jobs: Sequence[Job],
    *,
    executor: str = "pool",
    scheduler: str | None = None,
    workers: int | None = None,
    results_path: str | Path | None = None,
    resume: bool = False,
    logs_dir: str | Path | None = None,
    progress: Callable[[dict[str, Any], int, int], None] | None = None,
) -> CampaignResult:
    """Run ``jobs`` on ``executor`` (``pool``: ``workers`` processes, 1 = this process; ``dask``: the cluster
    at ``scheduler`` or a LocalCluster on 127.0.0.1), streaming each record to ``results_path`` (JSONL) as it
    arrives and to ``progress(record, done, total)``. ``resume``: keep the ``ok`` records already in
    ``results_path`` and run only the other jobs; otherwise the file starts afresh."""
    keys = [j.key for j in jobs]
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        raise ConfigError(f"campaign: job {dup!r} is listed twice")
    path = Path(results_path) if results_path is not None else None
    done: dict[str, dict[str, Any]] = {}
    if path is not None and resume:
        wanted = set(keys)
        for rec in read_records(path):
            if rec["key"] in wanted and rec.get("status") == "ok":
                done[rec["key"]] = rec
    todo = [j for j in jobs if j.key not in done]
    total = len(jobs)
    n_done = len(done)
    records = dict(done)
    stream = None
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        stream = path.open("a" if resume else "w", encoding="utf-8")
        if resume and path.stat().st_size > 0:
            stream.write("\n")  # a line cut short by a kill must not swallow the next record
    logs = str(logs_dir) if logs_dir is not None else None
    wall0 = time.perf_counter()
    ex = make_executor(executor, workers=workers, scheduler=scheduler) if todo else None
    try:
        if ex is not None:
            for i, out in ex.run(execute, [(j, logs) for j in todo]):
                job = todo[i]
                if isinstance(out, BaseException):  # the worker died (the job itself never raises)
                    rec = {**_record(job, f"worker failed: {out!r}"), "cpu_s": 0.0, "wall_s": 0.0}
                else:
                    rec = out
                records[job.key] = rec
                n_done += 1
                if stream is not None:
                    stream.write(json.dumps(rec, allow_nan=False, default=str) + "\n")
                    stream.flush()
                if progress is not None:
                    progress(rec, n_done, total)
    finally:
        if ex is not None:
            ex.close()
        if stream is not None:
            stream.close()
    ordered = [records[k] for k in keys]
    return CampaignResult(
        jobs=list(jobs),
        records=ordered,
        ran=len(todo),
        resumed=len(done),
        executor=ex.name if ex is not None else executor,
        results_path=path,
        cpu_s=sum(float(r.get("cpu_s") or 0.0) for r in ordered),
        wall_s=time.perf_counter() - wall0,
        errors=[r for r in ordered if r["status"] != "ok"],
    )


def parquet_rows(records: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Flat rows for Parquet: the job's identity and timing columns, then its figures."""
    rows = []
    for r in records:
        row = {k: v for k, v in r.items() if k != "result"}
        for k, v in (r.get("result") or {}).items():
            row.setdefault(k, v)
        rows.append(row)
    return rows
