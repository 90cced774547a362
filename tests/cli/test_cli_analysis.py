"""Analysis traps: creep force on one footing, identify refusing anti-skid runs, compare showing what each
run was, and report/compare JSON carrying every summary key (nested values as JSON objects)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rigctl.analysis.compare import nested_value, run_identity
from rigctl.analysis.identify import AntiskidRunError, identify_runs
from rigctl.analysis.plots import creep_force_series
from rigctl.base import paths
from rigctl.cli.main import main
from rigctl.runlog.reader import read_run
from rigctl.runlog.synthetic import SyntheticRun, write_log

T0_NS = 1_700_000_000_000_000_000


@pytest.fixture(autouse=True)
def _clean_env(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(paths.ENV_RIG, raising=False)
    monkeypatch.delenv("RIGCTL_BACKEND", raising=False)


def _sliding(path: Path, summary: dict[str, object] | None = None) -> Path:
    spec = SyntheticRun(v0_mps=12.0, decel_mps2=4.0, lock_from_s=0.05, lock_to_s=2.95, law="kraft", mu0=0.3)
    write_log(path, spec, T0_NS, frames=False, summary=summary)
    return path


def test_creep_force_estimate_and_truth_are_both_per_wheel(tmp_path: Path) -> None:
    # the synthetic log's estimate is the wheelset's true force; its truth is per wheel: on one footing
    # the two coincide (drawn raw they differed by 2x)
    run = read_run(_sliding(tmp_path / "r.mcap"))
    series = {label: (c, f) for label, c, f in creep_force_series(run)}
    (_, fe), (_, ft) = series["estimated (brake phase)"], series["truth"]
    braking = np.asarray(run.state["phase"]) == "brake"
    t_state = np.asarray(run.state["log_time_ns"])[braking]
    t_truth = np.asarray(run.truth["log_time_ns"])
    common = np.isin(t_truth, t_state)
    est = dict(zip(t_state.tolist(), fe.tolist(), strict=True))
    ratios = [
        est[t] / f for t, f in zip(t_truth[common].tolist(), ft[common].tolist(), strict=True) if abs(f) > 1
    ]
    assert ratios and np.median(ratios) == pytest.approx(1.0, rel=0.02)


def test_identify_refuses_an_antiskid_run_unless_asked(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = _sliding(tmp_path / "as.mcap", summary={"controller": "default", "manoeuvre": "synthetic"})
    run = read_run(log)
    with pytest.raises(AntiskidRunError, match="--controller none"):
        identify_runs([run])
    assert identify_runs([run], allow_antiskid=True).best  # still possible, knowingly
    assert main(["identify", str(log)]) == 2
    assert "anti-skid" in capsys.readouterr().err
    assert main(["identify", str(log), "--allow-antiskid", "--json"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["best"] and "unreliable" in out.err
    plain = _sliding(tmp_path / "none.mcap", summary={"controller": "none"})
    assert identify_runs([read_run(plain)]).best == "kraft"


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[Path, dict[str, object]]]:
    d = tmp_path_factory.mktemp("cmp")
    out = []
    for scenario, controller in (("dry", "default"), ("wet", "none")):
        res = _run_json(
            [
                "run",
                "paper-50kmh-12t",
                "--clock",
                "lockstep",
                "--log-dir",
                str(d / scenario),
                "--scenario",
                scenario,
                "--controller",
                controller,
                "--json",
            ]
        )
        out.append((Path(str(res["log"])), res))
    return out


def _run_json(argv: list[str]) -> dict[str, object]:
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(argv)
    assert code in (0, 1)
    return dict(json.loads(buf.getvalue()))


def test_compare_shows_manoeuvre_scenario_and_controller_per_run(
    two_runs: list[tuple[Path, dict[str, object]]], capsys: pytest.CaptureFixture[str]
) -> None:
    logs = [str(p) for p, _ in two_runs]
    assert main(["compare", *logs, "--json"]) == 0
    runs = json.loads(capsys.readouterr().out)["runs"]
    assert [(r["manoeuvre"], r["scenario"], r["controller"]) for r in runs] == [
        ("paper-50kmh-12t", "dry", "default"),
        ("paper-50kmh-12t", "wet", "none"),
    ]
    assert main(["compare", *logs]) == 0
    table = capsys.readouterr().out
    for word in ("manoeuvre", "scenario", "controller", "wet", "dry", "none", "default"):
        assert word in table


def test_report_and_compare_json_carry_every_summary_key_as_json(
    two_runs: list[tuple[Path, dict[str, object]]], capsys: pytest.CaptureFixture[str]
) -> None:
    """Every key of `rigctl run --json` comes back from the log with the same value; nested ones (loop,
    interlocks) as JSON objects, not text."""
    log, summary = two_runs[0]
    assert main(["report", str(log), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert main(["compare", str(log), "--json"]) == 0
    compared = json.loads(capsys.readouterr().out)["runs"][0]
    nested = [k for k, v in summary.items() if isinstance(v, dict)]
    assert {"loop", "interlocks"} <= set(nested)
    for key, value in summary.items():
        for got in (report, compared):
            assert key in got, key
            if isinstance(value, float):
                assert got[key] == pytest.approx(value, rel=1e-12), key
            else:
                assert got[key] == value, key
    assert report["scenario"] == "dry"


def test_identity_of_a_log_without_metadata(tmp_path: Path) -> None:
    run = read_run(_sliding(tmp_path / "bare.mcap"))
    ident = run_identity(run)
    assert ident["manoeuvre"] == "synthetic" and ident["scenario"] is None


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ('{"a": 1}', {"a": 1}),
        ("{'a': 1.5, 'b': 0}", {"a": 1.5, "b": 0}),
        ("\"{'a': 2}\"", {"a": 2}),
        ("plain", "plain"),
        ("{not python", "{not python"),
        (3.0, 3.0),
    ],
)
def test_nested_values_become_json_objects(text: object, value: object) -> None:
    assert nested_value(text) == value
