"""The Rerun view: --rerun parsing, a live recording saved to .rrd and read back, `rigctl view --save`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from rigctl.base.errors import ConfigError
from rigctl.runlog.live import DEFAULT_CONNECT_URL, RerunSpec
from rigctl.runlog.reader import read_run
from rigctl.runlog.synthetic import SyntheticRun
from rigctl.runlog.writer import RunLog

T0_NS = 1_700_000_000_000_000_000
DASHBOARD = {
    "/speeds/roller",
    "/speeds/wheel",
    "/creepage",
    "/pressure/cmd",
    "/pressure/measured",
    "/force/brake",
    "/force/adhesion",
    "/adhesion/vs_creepage",
    "/events",
    "/phase",
}


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("off", RerunSpec("off")),
        ("spawn", RerunSpec("spawn")),
        ("connect", RerunSpec("connect", url=DEFAULT_CONNECT_URL)),
        (
            "connect=rerun+http://127.0.0.1:9000/proxy",
            RerunSpec("connect", url="rerun+http://127.0.0.1:9000/proxy"),
        ),
        ("save=out/run.rrd", RerunSpec("save", path=Path("out/run.rrd"))),
    ],
)
def test_parse_rerun_spec(text: str, expected: RerunSpec) -> None:
    assert RerunSpec.parse(text) == expected


@pytest.mark.parametrize("text", ["", "save", "save=", "spawn=1", "web", "off=1"])
def test_parse_rerun_spec_rejects(text: str) -> None:
    with pytest.raises(ConfigError, match="--rerun"):
        RerunSpec.parse(text)


def _rrd_columns(path: Path) -> dict[str, dict[str, np.ndarray]]:
    """entity path → {column name → values} of a saved recording (first recording store)."""
    out: dict[str, dict[str, list[object]]] = {}
    for chunk in RrdReader(path).stream().collect().stream():
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        cols = out.setdefault(chunk.entity_path, {})
        for name in batch.schema.names:
            cols.setdefault(name, []).extend(batch.column(name).to_pylist())
    return {e: {k: np.asarray(v, dtype=object) for k, v in c.items()} for e, c in out.items()}


def _scalars(cols: dict[str, np.ndarray]) -> np.ndarray:
    return np.asarray([v[0] for v in cols["Scalars:scalars"]], dtype=float)


def test_live_view_saved_recording_has_the_dashboard_and_the_values(tmp_path: Path) -> None:
    rrd = tmp_path / "live.rrd"
    spec = SyntheticRun(v0_mps=2.0, decel_mps2=4.0, lock_from_s=0.1, lock_to_s=0.2)
    cycles = list(spec.cycles())
    with RunLog(tmp_path / "live.mcap", rerun=RerunSpec.parse(f"save={rrd}")) as log:
        log.event(T0_NS, "warning", "wheel slide")
        for i, (state, truth) in enumerate(cycles):
            t_ns = T0_NS + i * 1_000_000
            log.state(t_ns, state)
            log.truth(t_ns, truth)
            log.control(t_ns, "wsp", {"slip": float(state["creepage"])})
    data = _rrd_columns(rrd)
    assert set(data) >= DASHBOARD | {"/truth/mu", "/control/wsp/slip"}
    roller = _scalars(data["/speeds/roller"])
    order = np.argsort(
        np.asarray(data["/speeds/roller"]["run_time"], dtype="timedelta64[ns]").astype(np.int64)
    )
    np.testing.assert_array_equal(roller[order], [s["roller_speed_mps"] for s, _ in cycles])
    assert len(data["/adhesion/vs_creepage"]["Points2D:positions"]) == len(cycles)
    phases = [t[0] for t in data["/phase"]["TextLog:text"]]
    assert phases == ["phase: coast", "phase: brake", "phase: release"]
    assert [t[0] for t in data["/events"]["TextLog:text"]] == ["wheel slide"]
    assert [lv[0] for lv in data["/events"]["TextLog:level"]] == ["WARN"]
    # the dashboard blueprint travels with the recording
    assert RrdReader(rrd).blueprints()


def test_view_saves_a_finished_log_with_the_same_entities(
    tmp_path: Path, cli: Callable[[list[str]], int]
) -> None:
    from rigctl.runlog.synthetic import write_log

    mcap_path = tmp_path / "done.mcap"
    spec = SyntheticRun(v0_mps=2.0, decel_mps2=4.0, lock_from_s=0.1, lock_to_s=0.2)
    write_log(mcap_path, spec, T0_NS, frames=False)
    rrd = tmp_path / "view.rrd"
    assert cli(["view", str(mcap_path), "--save", str(rrd)]) == 0
    data = _rrd_columns(rrd)
    assert set(data) >= DASHBOARD | {"/truth/mu", "/control/synthetic/creepage"}
    run = read_run(mcap_path)
    order = np.argsort(np.asarray(data["/creepage"]["run_time"], dtype="timedelta64[ns]").astype(np.int64))
    np.testing.assert_array_equal(_scalars(data["/creepage"])[order], run.state["creepage"])
