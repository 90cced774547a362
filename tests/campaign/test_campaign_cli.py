"""``rigctl campaign FILE``: a campaign file (manoeuvre × scenario × controller × seed, and runs one by one)
run on the pool and on a Dask LocalCluster (127.0.0.1) with the same per-run results, streamed to JSONL,
resumed, written to Parquet; bad files exit 2 naming the file, the field and the rule."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from rigctl.campaign.campaign import read_records
from rigctl.campaign.spec import load_campaign
from rigctl.cli.main import main

SHORT = {
    "name": "short",
    "v0_kmh": 20,
    "axle_load_t": 12,
    "brake": {"pressure_bar": 4.0, "ramp_s": 1.0},
    "antiskid": {"enabled": True, "controller": "default"},
}


@pytest.fixture
def campaign_file(tmp_path: Path) -> Path:
    (tmp_path / "manoeuvres").mkdir()
    (tmp_path / "manoeuvres" / "short.yaml").write_text(yaml.safe_dump(SHORT))
    f = tmp_path / "c.yaml"
    f.write_text(
        yaml.safe_dump(
            {
                "name": "cli-test",
                "manoeuvres": ["manoeuvres/short.yaml"],  # relative to the campaign file's folder
                "controllers": ["none", "default"],
                "runs": [{"manoeuvre": "manoeuvres/short.yaml", "scenario": "wet", "seed": 3}],
            }
        )
    )
    return f


def _figures(records: list[dict]) -> dict[str, dict]:
    return {r["key"]: r["result"] for r in records}


def test_a_campaign_file_expands_into_its_runs(campaign_file: Path) -> None:
    c = load_campaign(campaign_file)
    assert c.name == "cli-test"
    got = [
        (Path(j.manoeuvre).name, j.scenario and Path(j.scenario).stem, j.controller, j.seed) for j in c.jobs
    ]
    assert got == [
        ("short.yaml", None, "none", 0),
        ("short.yaml", None, "default", 0),
        ("short.yaml", "wet", None, 3),
    ]


def test_campaign_on_the_pool_and_on_dask_streams_resumes_and_writes_parquet(
    campaign_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    results = tmp_path / "r.jsonl"
    pq = tmp_path / "r.parquet"
    args = ["campaign", str(campaign_file), "--results", str(results), "--json"]
    assert main([*args, "--jobs", "2", "--parquet", str(pq)]) == 0
    pool = json.loads(capsys.readouterr().out)
    assert pool["runs"] == pool["ran"] == pool["ok"] == 3 and pool["failed"] == 0
    assert pool["executor"] == "pool"
    recs = read_records(results)  # streamed: one line per finished run
    assert len(recs) == 3 and all(r["status"] == "ok" and r["pass"] for r in recs)
    assert {r["result"]["result"] for r in recs} == {"ok"}
    assert next(r for r in recs if r["seed"] == 3)["scenario"].endswith("wet.yaml")
    import pyarrow.parquet as pq_mod

    t = pq_mod.read_table(pq)
    assert t.num_rows == 3 and {"s_stop_m", "controller", "seed", "scenario", "cpu_s"} <= set(t.column_names)

    # resume: drop one finished run from the stream (as a kill before it finished would): only it runs again
    lines = results.read_text().splitlines()
    results.write_text("\n".join(lines[:2]) + "\n")
    assert main([*args, "--jobs", "1", "--resume"]) == 0
    resumed = json.loads(capsys.readouterr().out)
    assert resumed["ran"] == 1 and resumed["resumed"] == 2
    assert _figures(resumed["records"]) == _figures(pool["records"])  # lockstep: the same run

    # the same campaign on a Dask LocalCluster (127.0.0.1): identical per-run figures
    dres = tmp_path / "d.jsonl"
    assert main(["campaign", str(campaign_file), "--results", str(dres), "--json", "--executor", "dask"]) == 0
    dask = json.loads(capsys.readouterr().out)
    assert dask["executor"] == "dask" and dask["ok"] == 3
    assert _figures(dask["records"]) == _figures(pool["records"])


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        ({"manoeuvres": ["paper-50kmh-12t"], "sceanrios": ["wet"]}, "sceanrios: unknown field"),
        ({"manoeuvres": ["no-such-manoeuvre"]}, "manoeuvres.0: no-such-manoeuvre: no such manoeuvre"),
        ({"manoeuvres": ["paper-50kmh-12t"], "scenarios": ["dry", "nope"]}, "scenarios.1: nope: no such"),
        ({"manoeuvres": ["paper-50kmh-12t"], "controllers": ["no-such-ctl"]}, "controllers.0:"),
        ({"manoeuvres": ["paper-50kmh-12t"], "controllers": ["external"]}, "controllers.0: 'external' needs"),
        ({"manoeuvres": ["paper-50kmh-12t"], "seeds": [0, -1]}, "seeds.1"),
        ({"scenarios": ["wet"]}, "manoeuvres: a campaign needs at least one manoeuvre"),
        ({"runs": [{"manoeuvre": "paper-50kmh-12t"}], "seeds": [1]}, "seeds: given without manoeuvres"),
        ({"manoeuvres": ["paper-50kmh-12t"], "seeds": [1, 1]}, "is run 1 again"),
        ({"runs": [{"manoeuvre": "paper-50kmh-12t", "sede": 1}]}, "runs.0.sede: unknown field"),
    ],
)
def test_bad_campaign_files_exit_2_naming_file_field_and_rule(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: dict, expected: str
) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(content))
    assert main(["campaign", str(f), "--results", str(tmp_path / "r.jsonl")]) == 2
    err = capsys.readouterr().err
    assert str(f) in err and expected in err, err
    assert not (tmp_path / "r.jsonl").exists()  # nothing ran


def test_campaign_flags_are_checked(
    tmp_path: Path, campaign_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["campaign", str(campaign_file), "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "--scheduler is for --executor dask" in capsys.readouterr().err
    assert main(["campaign", str(campaign_file), "--jobs", "0"]) == 2
    assert "--jobs" in capsys.readouterr().err
    assert main(["campaign", str(tmp_path / "missing.yaml")]) == 2
    assert "missing.yaml" in capsys.readouterr().err
