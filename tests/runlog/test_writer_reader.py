"""Round trip of the run log: every topic has a schema, values come back exactly, truncated files are read."""

from __future__ import annotations

import json
import math
import threading
from pathlib import Path

import can
import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from rigctl.runlog import schemas
from rigctl.runlog.reader import read_run
from rigctl.runlog.synthetic import SyntheticRun, write_log
from rigctl.runlog.writer import RunLog, default_log_path, encode_metadata_value, versions_metadata

T0_NS = 1_700_000_000_000_000_000


@pytest.fixture(scope="module")
def synthetic_log(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, SyntheticRun, int]:
    path = tmp_path_factory.mktemp("runlog") / "synthetic.mcap"
    spec = SyntheticRun(v0_mps=3.0, decel_mps2=3.0, lock_from_s=0.2, lock_to_s=0.4)
    n = write_log(path, spec, T0_NS, summary={"overruns": 2, "log": str(path)})
    return path, spec, n


def test_every_topic_has_a_json_schema_and_messages_validate(
    synthetic_log: tuple[Path, SyntheticRun, int],
) -> None:
    path, _, _ = synthetic_log
    seen: dict[str, int] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)  # the seeking reader: the finished file has a summary and indexes
        summary = reader.get_summary()
        assert summary is not None
        topics = {ch.topic for ch in summary.channels.values()}
        assert {"/can/frames", "/rig/state", "/sim/truth", "/events", "/control/synthetic"} <= topics
        for schema, channel, message in reader.iter_messages():
            assert schema is not None and schema.encoding == "jsonschema"
            assert channel.message_encoding == "json"
            if seen.get(channel.topic, 0) < 3:
                jsonschema.validate(json.loads(message.data), json.loads(schema.data))
            seen[channel.topic] = seen.get(channel.topic, 0) + 1
    assert set(seen) == topics


def test_events_use_foxglove_log_schema_exactly(synthetic_log: tuple[Path, SyntheticRun, int]) -> None:
    path, _, _ = synthetic_log
    with open(path, "rb") as f:
        for schema, _channel, message in make_reader(f).iter_messages(topics=["/events"]):
            assert schema is not None and schema.name == "foxglove.Log"
            body = json.loads(schema.data)
            assert set(body["properties"]) == {"timestamp", "level", "message", "name", "file", "line"}
            msg = json.loads(message.data)
            assert msg["timestamp"] == {"sec": T0_NS // 10**9, "nsec": T0_NS % 10**9}
            assert msg["level"] == 2 and msg["message"] == "synthetic run start"
            assert msg["file"].endswith("synthetic.py") and msg["line"] > 0


def test_state_truth_and_frames_read_back_exactly(synthetic_log: tuple[Path, SyntheticRun, int]) -> None:
    path, spec, n = synthetic_log
    run = read_run(path)
    assert not run.truncated
    expected = list(spec.cycles())
    assert len(run.state["t_s"]) == n == len(expected)
    for key in ("t_s", "roller_speed_mps", "creepage", "distance_m", "adhesion_force_n"):
        np.testing.assert_array_equal(run.state[key], [float(s[key]) for s, _ in expected])
    assert run.state["phase"].dtype.kind == "U"
    assert list(run.state["phase"][:2]) == ["coast", "coast"]
    assert run.state["antiskid_active"].dtype == bool and run.state["antiskid_active"].any()
    np.testing.assert_array_equal(run.truth["mu"], [t["mu"] for _, t in expected])
    np.testing.assert_array_equal(
        run.state["log_time_ns"], T0_NS + np.round(run.state["t_s"] * 1e9).astype(np.int64)
    )
    assert len(run.frames) == 6 * n
    assert run.frames.data[0] == bytes(range(8))
    assert list(run.frames.direction[:6]) == ["tx", "tx", "rx", "rx", "rx", "rx"]
    assert run.summary == {"overruns": 2, "log": str(path)}
    assert run.metadata["manoeuvre"]["name"] == "synthetic"
    assert run.schemas["/events"] == "foxglove.Log"
    assert run.control["synthetic"]["creepage"].size == n


def test_nan_numpy_scalars_and_late_fields(tmp_path: Path) -> None:
    path = tmp_path / "odd.mcap"
    with RunLog(path) as log:
        log.state(
            T0_NS, {"t_s": 0.0, "phase": "spinup", "x": math.nan, "y": np.float32(1.5), "ok": np.bool_(True)}
        )
        log.state(
            T0_NS + 1, {"t_s": 0.001, "phase": "spinup", "x": 2.0, "y": math.inf, "ok": False, "late": 7}
        )
    run = read_run(path)
    assert math.isnan(run.state["x"][0]) and run.state["x"][1] == 2.0
    assert run.state["y"][0] == 1.5 and math.isnan(run.state["y"][1])
    assert list(run.state["ok"]) == [True, False]
    assert math.isnan(run.state["late"][0]) and run.state["late"][1] == 7.0


def test_truncated_file_is_read_up_to_the_last_complete_chunk(
    synthetic_log: tuple[Path, SyntheticRun, int], tmp_path: Path
) -> None:
    path, spec, n = synthetic_log
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    run = read_run(cut)
    assert run.truncated
    got = len(run.state["t_s"])
    assert 0 < got < n
    # what was read is an exact prefix of the run
    np.testing.assert_array_equal(run.state["t_s"], [float(s["t_s"]) for s, _ in list(spec.cycles())[:got]])
    # the library's default reader needs the summary this file lacks: it fails or yields less than we read
    with open(cut, "rb") as f:
        try:
            default_count = sum(1 for _ in make_reader(f).iter_messages(topics=["/rig/state"]))
        except Exception:
            default_count = 0
    assert default_count < got


def test_many_threads_enqueue_without_loss(tmp_path: Path) -> None:
    path = tmp_path / "threads.mcap"
    per_thread = 2000
    with RunLog(path) as log:

        def produce(k: int) -> None:
            for i in range(per_thread):
                log.event(T0_NS + i, "debug", f"{k}:{i}", name=f"t{k}")
                log.frame(T0_NS + i, can.Message(arbitration_id=k, data=bytes([i & 0xFF])), "rx")

        threads = [threading.Thread(target=produce, args=(k,)) for k in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    run = read_run(path)
    assert len(run.events) == 4 * per_thread
    assert len(run.frames) == 4 * per_thread
    for k in range(4):
        mine = [e.message for e in run.events if e.name == f"t{k}"]
        assert mine == [f"{k}:{i}" for i in range(per_thread)]


def test_default_log_path_is_utc_stamped_and_never_overwrites(tmp_path: Path) -> None:
    ns = 1_710_411_302_000_000_000  # 2024-03-14T10:15:02Z
    first = default_log_path(tmp_path, "brake 100 km/h", ns)
    assert first == tmp_path / "20240314T101502Z-brake_100_km_h.mcap"
    first.write_bytes(b"")
    assert default_log_path(tmp_path, "brake 100 km/h", ns).name == "20240314T101502Z-brake_100_km_h-1.mcap"


def test_metadata_values_keep_their_type_and_versions_have_a_commit(tmp_path: Path) -> None:
    assert encode_metadata_value("a") == "a"
    assert encode_metadata_value(3) == "3"
    assert encode_metadata_value(math.nan) == "null"
    versions = versions_metadata()
    assert "rigctl" in versions and "git_commit" in versions and "mcap" in versions


def test_frame_schema_fields(tmp_path: Path) -> None:
    path = tmp_path / "f.mcap"
    with RunLog(path) as log:
        log.frame(
            T0_NS,
            can.Message(arbitration_id=0x1ABCDE, is_extended_id=True, data=b"\x01\xff", timestamp=12.5),
            "tx",
        )
    with open(path, "rb") as f:
        ((schema, _, message),) = list(make_reader(f).iter_messages(topics=[schemas.TOPIC_FRAMES]))
    body = json.loads(message.data)
    assert body == {
        "timestamp": {"sec": 12, "nsec": 500_000_000},
        "bus_timestamp_s": 12.5,
        "id": 0x1ABCDE,
        "extended": True,
        "dlc": 2,
        "data": [1, 255],
        "direction": "tx",
        "error_frame": False,
        "remote_frame": False,
    }
    assert schema is not None
    jsonschema.validate(body, json.loads(schema.data))


def test_a_log_killed_before_its_first_flush_reads_as_empty(tmp_path: Path) -> None:
    from rigctl.base.errors import RigctlError

    for name, content in {"empty.mcap": b"", "magic.mcap": b"\x89MCAP0\r\n", "half.mcap": b"\x89MC"}.items():
        (tmp_path / name).write_bytes(content)
        run = read_run(tmp_path / name)
        assert run.truncated and len(run.state.get("t_s", ())) == 0 and len(run.frames) == 0
    (tmp_path / "text.mcap").write_bytes(b"not a log at all")
    with pytest.raises(RigctlError, match="not an MCAP run log"):
        read_run(tmp_path / "text.mcap")
