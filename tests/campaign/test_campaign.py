"""Campaigns (``rigctl.campaign.campaign``): the same per-cell results on the process pool and on a Dask
LocalCluster (127.0.0.1 only), JSONL written as each job finishes, ``--resume`` after a kill running only the
missing jobs, logs of failed cells kept, Parquet tables readable with DuckDB and polars."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import rigctl
from rigctl.campaign.bench import BenchCell
from rigctl.campaign.campaign import (
    cell_jobs,
    parquet_rows,
    read_records,
    run_campaign,
    run_jobs,
)
from rigctl.campaign.results import write_parquet
from rigctl.cli.main import main

REPO = Path(__file__).resolve().parents[2]
SRC = Path(rigctl.__file__).resolve().parents[1]
CELLS = [
    BenchCell("mu0.4 50km/h 12t", 50.0, 12.0, 0.4),
    BenchCell("mu0.14 50km/h 12t", 50.0, 12.0, 0.14),
    BenchCell("mu0.07 50km/h 16t", 50.0, 16.0, 0.07),
]


def _figures(records: list[dict]) -> dict[str, dict]:
    return {r["key"]: r["result"] for r in records}


def test_pool_and_dask_local_cluster_give_identical_per_cell_results(tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    jobs = [
        *cell_jobs(CELLS, ["none", "default"], plant="model"),
        *cell_jobs(CELLS[:1], ["default"], plant="stack"),
    ]
    pool = run_campaign(jobs, executor="pool", workers=2, results_path=tmp_path / "pool.jsonl")
    dask = run_campaign(jobs, executor="dask", workers=2, results_path=tmp_path / "dask.jsonl")
    serial = run_campaign(jobs, executor="pool", workers=1)
    assert pool.executor == "pool" and dask.executor == "dask" and serial.executor == "serial"
    assert not pool.errors and not dask.errors
    assert [r["key"] for r in pool.records] == [j.key for j in jobs] == [r["key"] for r in dask.records]
    assert _figures(pool.records) == _figures(dask.records) == _figures(serial.records)
    # the stream holds every job once, in completion order
    assert sorted(r["key"] for r in read_records(tmp_path / "dask.jsonl")) == sorted(j.key for j in jobs)
    pids = {r["worker"] for r in dask.records}
    assert all(not w.endswith(f":{os.getpid()}") for w in pids)  # they ran in the cluster's workers
    assert [r.cell for r in pool.cell_results()] == [j.cell.name for j in jobs]


def test_dask_executor_on_an_existing_scheduler_and_bad_addresses(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    from rigctl.base.errors import ConfigError

    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=None, processes=True
    ) as cluster:
        addr = cluster.scheduler_address
        assert addr.startswith("tcp://127.0.0.1:")
        res = run_campaign(cell_jobs(CELLS[:1], ["wsp"], plant="model"), executor="dask", scheduler=addr)
        assert res.records[0]["status"] == "ok"
    with pytest.raises(ConfigError, match="expected tcp://HOST:PORT"):
        run_campaign(cell_jobs(CELLS[:1], ["wsp"], plant="model"), executor="dask", scheduler="localhost")
    with pytest.raises(ConfigError, match="--scheduler is for --executor dask"):
        run_campaign(cell_jobs(CELLS[:1], ["wsp"], plant="model"), scheduler="tcp://127.0.0.1:1")


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(SRC), env.get("PYTHONPATH", "")])
    return env


BENCH = ["bench", "antiskid", "--plant", "model", "--controllers", "none,wsp,default", "--json"]
CELL_GLOB = "mu0.4 50km/h*,mu0.07 50km/h*,mu0.2 50km/h*"  # 9 cells × 3 controllers = 27 jobs


def test_resume_after_a_kill_runs_only_the_missing_cells(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    stream = tmp_path / "campaign.jsonl"
    args = [*BENCH, "--cells", CELL_GLOB, "--results", str(stream), "--jobs", "1"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "rigctl", *args],
        env=_env(),
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and len(read_records(stream)) < 4 and proc.poll() is None:
            time.sleep(0.05)
        assert proc.poll() is None, "the campaign ended before it could be killed"
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    with stream.open("a") as f:
        f.write('{"key": "cell|model|half a line')  # what a kill mid-write leaves
    before = read_records(stream)
    done_keys = {r["key"] for r in before}
    assert 4 <= len(before) < 27

    rc = main([*args, "--resume"])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data["results"]) == 27  # the whole campaign is reported, resumed cells included
    assert data["campaign"]["resumed"] == len(before) and data["campaign"]["ran"] == 27 - len(before)
    after = read_records(stream)
    new = after[len(before) :]
    assert {r["key"] for r in new}.isdisjoint(done_keys)  # nothing done before ran again
    assert {r["key"] for r in after} == {r["key"] for r in before} | {r["key"] for r in new}
    assert len({r["key"] for r in after}) == 27 == len(after)
    assert all(r["worker"].endswith(f":{os.getpid()}") for r in new)  # --jobs 1: in this process


def test_failed_stack_cells_keep_their_logs(tmp_path: Path) -> None:
    from rigctl.runlog.reader import read_run

    cell = BenchCell("mu0.14 50km/h 12t", 50.0, 12.0, 0.14)
    res = run_campaign(cell_jobs([cell], ["none", "default"], plant="stack"), workers=1, logs_dir=tmp_path)
    failed, passed = res.records
    assert failed["pass"] is False and passed["pass"] is True
    assert passed["log"] is None
    run = read_run(failed["log"])  # the very run that failed: the same figures as the cell's
    assert run.summary["s_stop_m"] == pytest.approx(failed["result"]["s_stop_m"], rel=1e-12)
    assert run.summary["controller"] == "none"
    assert [p.name for p in tmp_path.iterdir()] == ["cell_stack_mu0.14_50km_h_12t_none_seed=0"]


def test_manoeuvre_campaign_to_parquet_read_by_duckdb_and_polars(tmp_path: Path) -> None:
    duckdb = pytest.importorskip("duckdb")
    pl = pytest.importorskip("polars")
    m = REPO / "configs" / "manoeuvres" / "paper-50kmh-12t.yaml"
    wet = REPO / "sim" / "scenarios" / "wet.yaml"
    jobs = run_jobs([m], [None, wet], ["none", "default"], seeds=[0, 1])
    res = run_campaign(jobs, workers=2, logs_dir=tmp_path / "logs")
    assert len(res.records) == 8 and not res.errors
    out = write_parquet(tmp_path / "c.parquet", parquet_rows(res.records))
    q = duckdb.sql(
        f"SELECT controller, count(*) AS n, max(wheel_lock_s) AS lock FROM '{out}' GROUP BY controller "
        "ORDER BY controller"
    ).fetchall()
    assert [(c, n) for c, n, _ in q] == [("default", 4), ("none", 4)]
    df = pl.read_parquet(out)
    assert df.height == 8 and {"s_stop_m", "cpu_s", "seed", "scenario", "pass"} <= set(df.columns)
    # the logs of runs that ended ok are not kept
    assert all(r["log"] is None for r in res.records if r["pass"])


def test_rigctl_runs_collects_a_log_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    duckdb = pytest.importorskip("duckdb")
    m = str(REPO / "configs" / "manoeuvres" / "paper-50kmh-12t.yaml")
    for ctrl in ("wsp", "default"):
        args = [
            "run",
            m,
            "--clock",
            "lockstep",
            "--json",
            "--controller",
            ctrl,
            "--log-dir",
            str(tmp_path / "l"),
        ]
        assert main(args) == 0
    capsys.readouterr()
    out = tmp_path / "runs.parquet"
    assert main(["runs", str(tmp_path / "l"), "--parquet", str(out)]) == 0
    rows = duckdb.sql(
        f'SELECT controller, result, "interlocks.clamped_high", "versions.rigctl" FROM \'{out}\' ORDER BY 1'
    ).fetchall()
    assert rows == [("default", "ok", 0, rigctl.__version__), ("wsp", "ok", 0, rigctl.__version__)]
    assert main(["runs", str(tmp_path / "empty-does-not-exist")]) == 2


def test_bench_cli_campaign_flags(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = [*BENCH, "--cells", "mu0.4 50km/h 12t", "--results", str(tmp_path / "s.jsonl")]
    assert main([*args, "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "--scheduler is for --executor dask" in capsys.readouterr().err
    pq = tmp_path / "cells.parquet"
    assert main([*args, "--jobs", "1", "--parquet", str(pq)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["campaign"] == {
        "executor": "serial",
        "ran": 3,
        "resumed": 0,
        "errors": 0,
        "results": str(tmp_path / "s.jsonl"),
        "parquet": str(pq),
        "logs": None,  # the model plant writes no run logs
    }
    import pyarrow.parquet as pq_mod

    t = pq_mod.read_table(pq)
    assert t.num_rows == 3 and set(t.column("controller").to_pylist()) == {"none", "wsp", "default"}


def test_campaign_workers_use_the_compiled_stepper_where_numba_is_installed(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A worker switches the compiled stepper on by itself only when numba is there; an explicit
    ``RIGCTL_COMPILED_STEPPER`` (on or off) is the user's and is kept."""
    import importlib.util

    from rigctl.campaign.executors import compiled_stepper_by_default
    from rigctl.model.compiled import ENV_VAR

    have_numba = importlib.util.find_spec("numba") is not None
    # setenv first: monkeypatch records the variable's original state only when it touches an existing one,
    # and compiled_stepper_by_default sets it directly — without this the "1" outlived the test, and every
    # later subprocess of this pytest worker ran the compiled stepper (scipy imported, numba's start-up)
    monkeypatch.setenv(ENV_VAR, "")
    monkeypatch.delenv(ENV_VAR)
    assert compiled_stepper_by_default() is have_numba
    assert (os.environ.get(ENV_VAR) == "1") is have_numba
    monkeypatch.setenv(ENV_VAR, "0")
    assert compiled_stepper_by_default() is False
    assert os.environ[ENV_VAR] == "0"
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None)
    monkeypatch.delenv(ENV_VAR, raising=False)
    assert compiled_stepper_by_default() is False
    assert ENV_VAR not in os.environ
