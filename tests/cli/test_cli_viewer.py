"""Every viewer path works or says why and what to do; none changes a run's exit code or shows a traceback."""

from __future__ import annotations

import json
import socket
from pathlib import Path

import pytest

from rigctl.base import paths
from rigctl.cli.main import main
from rigctl.runlog import live
from rigctl.runlog.live import LiveView, RerunSpec, viewer_problem
from rigctl.runlog.synthetic import SyntheticRun, write_log

T0_NS = 1_700_000_000_000_000_000
MANOEUVRE = "paper-50kmh-12t"


@pytest.fixture(autouse=True)
def _headless(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.delenv(paths.ENV_RIG, raising=False)
    monkeypatch.delenv("RIGCTL_BACKEND", raising=False)


def _closed_port_url() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    return f"rerun+http://127.0.0.1:{port}/proxy"


def test_problems_say_what_to_do(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert viewer_problem(RerunSpec("off")) is None
    spawn = viewer_problem(RerunSpec("spawn"))
    assert spawn is not None and "display" in spawn and "save=" in spawn
    url = _closed_port_url()
    conn = viewer_problem(RerunSpec("connect", url=url))
    assert conn is not None and url in conn and "rerun" in conn
    target = tmp_path / "new" / "deeper" / "run.rrd"
    assert viewer_problem(RerunSpec("save", path=target)) is None
    assert target.parent.is_dir()  # the missing folder is made, not silently skipped
    blocker = tmp_path / "file"
    blocker.write_text("")
    bad = viewer_problem(RerunSpec("save", path=blocker / "x.rrd"))
    assert bad is not None and "cannot create" in bad
    monkeypatch.setattr(live, "rerun_available", lambda: False)
    missing = viewer_problem(RerunSpec("save", path=target))
    assert missing is not None and "rigctl[viewer]" in missing


def test_a_live_view_that_cannot_open_never_raises(capsys: pytest.CaptureFixture[str]) -> None:
    view = LiveView(RerunSpec("spawn"), "x")
    assert not view.active
    view.state(1, {"t_s": 0.0})
    view.close()
    assert "live view off" in capsys.readouterr().err


@pytest.mark.parametrize("rerun", ["spawn", "connect=CLOSED"])
def test_run_goes_on_without_the_view_and_keeps_its_exit_code(
    rerun: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rerun = rerun.replace("CLOSED", _closed_port_url())
    code = main(
        ["run", MANOEUVRE, "--clock", "lockstep", "--log-dir", str(tmp_path), "--rerun", rerun, "--json"]
    )
    out = capsys.readouterr()
    summary = json.loads(out.out)
    assert code == 0 and summary["result"] == "ok"
    assert "live view off" in out.err and "Traceback" not in out.err
    assert Path(summary["log"]).is_file()


def test_run_saves_the_view_into_a_folder_it_makes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rrd = tmp_path / "not" / "yet" / "run.rrd"
    code = main(
        [
            "run",
            MANOEUVRE,
            "--clock",
            "lockstep",
            "--log-dir",
            str(tmp_path),
            "--rerun",
            f"save={rrd}",
            "--json",
        ]
    )
    assert code == 0
    assert rrd.is_file() and rrd.stat().st_size > 1000


def test_run_with_no_log_says_the_view_needs_the_log(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rrd = tmp_path / "run.rrd"
    assert (
        main(["run", MANOEUVRE, "--clock", "lockstep", "--no-log", "--rerun", f"save={rrd}", "--json"]) == 0
    )
    assert "--no-log" in capsys.readouterr().err


def test_view_without_a_display_or_viewer_says_what_to_do(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = tmp_path / "run.mcap"
    write_log(log, SyntheticRun(), T0_NS, frames=False)
    assert main(["view", str(log)]) == 2
    err = capsys.readouterr().err
    assert "display" in err and "--save RUN.rrd" in err
    assert "Traceback" not in err
    assert main(["view", str(log), "--connect", _closed_port_url()]) == 2
    assert "no Rerun viewer listening" in capsys.readouterr().err
    rrd = tmp_path / "out" / "v.rrd"
    assert main(["view", str(log), "--save", str(rrd)]) == 0
    assert rrd.is_file()
