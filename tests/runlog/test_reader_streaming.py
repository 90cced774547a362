"""The streaming reader: the same columns as decoding every message and building them at once, memory of the
order of the columns (not of the file), frames read on first use, and ``fields`` restricting the columns."""

from __future__ import annotations

import json
import random
import tracemalloc
from pathlib import Path
from typing import Any

import can
import numpy as np
import pytest
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader

from rigctl.analysis.metrics import METRIC_FIELDS
from rigctl.analysis.report import build_report
from rigctl.runlog import reader as reader_mod
from rigctl.runlog.reader import read_run, records_to_columns
from rigctl.runlog.writer import RunLog

T0_NS = 1_700_000_000_000_000_000


def _reference_columns(path: Path, topic: str) -> dict[str, np.ndarray]:
    """Every message of ``topic`` decoded with json and turned into columns at once (the old reader)."""
    times: list[int] = []
    recs: list[dict[str, Any]] = []
    channels: dict[int, str] = {}
    with open(path, "rb") as f:
        for rec in StreamReader(f, skip_magic=False, emit_chunks=False).records:
            if isinstance(rec, Channel):
                channels[rec.id] = rec.topic
            elif isinstance(rec, Message) and channels.get(rec.channel_id) == topic:
                times.append(rec.log_time)
                recs.append(json.loads(rec.data))
    return records_to_columns(times, recs)


def _awkward_log(path: Path, n: int) -> None:
    """Records whose keys appear late, vanish, are null, change type; small chunks (many batches)."""
    rng = random.Random(3)
    with RunLog(path, chunk_size=4096, threaded=False) as log:
        for i in range(n):
            rec: dict[str, Any] = {"t_s": i * 1e-3, "phase": "brake" if i > n // 3 else "coast"}
            if i > n // 2:
                rec["late_field"] = rng.random()
            if i % 7:
                rec["sometimes"] = rng.random()
            rec["maybe_null"] = None if i < n // 4 else float("nan") if i % 5 == 0 else rng.random()
            rec["flag"] = bool(i % 3)
            rec["mixed"] = 1.5 if i < n // 2 else True  # a number column that later holds a bool
            rec["text_later"] = None if i < 100 else f"s{i % 4}"
            log.state(T0_NS + i * 1_000_000, rec)
            log.truth(T0_NS + i * 1_000_000, {"t_s": i * 1e-3, "mu": rng.random()})


def test_streamed_columns_equal_the_all_at_once_ones(tmp_path: Path) -> None:
    path = tmp_path / "awkward.mcap"
    _awkward_log(path, 3000)
    run = read_run(path)
    for topic, cols in (("/rig/state", run.state), ("/sim/truth", run.truth)):
        ref = _reference_columns(path, topic)
        assert cols.keys() == ref.keys()
        for key in ref:
            assert cols[key].dtype == ref[key].dtype, key
            np.testing.assert_array_equal(cols[key], ref[key], err_msg=key)


def test_fields_restricts_the_columns(tmp_path: Path) -> None:
    path = tmp_path / "awkward.mcap"
    _awkward_log(path, 500)
    run = read_run(path, fields=("t_s", "flag"))
    assert set(run.state) == {"log_time_ns", "t_s", "flag"} and set(run.truth) == {"log_time_ns", "t_s"}
    np.testing.assert_array_equal(run.state["flag"], read_run(path).state["flag"])


def _noisy_run(path: Path, cycles: int) -> None:
    rng = random.Random(4)
    with RunLog(path, threaded=False) as log:
        for i in range(cycles):
            t_ns = T0_NS + i * 1_000_000
            v = max(0.0, 12.0 - 2.0 * i * 1e-3)
            for k in range(4):
                log.frame(
                    t_ns,
                    can.Message(arbitration_id=0x100 + k, data=rng.randbytes(8), timestamp=i * 1e-3),
                    "rx",
                )
            log.state(
                t_ns,
                {
                    "t_s": i * 1e-3,
                    "phase": "brake" if i > 200 else "coast",
                    "roller_speed_mps": v + rng.gauss(0, 0.002),
                    "wheel_speed_mps": v * 0.998 + rng.gauss(0, 0.002),
                    "creepage": 0.002 + rng.gauss(0, 1e-4),
                    "distance_m": i * 1e-3 * 12.0,
                    "brake_force_n": 300 + rng.gauss(0, 1.0),
                    "pressure_bar": 4.0 + rng.gauss(0, 0.01),
                },
            )
            log.truth(
                t_ns,
                {"t_s": i * 1e-3, "mu": 0.1 + rng.gauss(0, 0.01), "creep_force_n": 90 + rng.gauss(0, 1.0)},
            )


def test_reading_for_a_report_takes_less_memory_than_the_file(tmp_path: Path) -> None:
    path = tmp_path / "noisy.mcap"
    _noisy_run(path, 20_000)
    size = path.stat().st_size
    tracemalloc.start()
    try:
        run = read_run(path, fields=METRIC_FIELDS)
        build_report(run)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak <= 2 * size, (peak, size)  # the acceptance bound; in practice well under 1x
    tracemalloc.start()
    try:
        read_run(path)  # every column, frames not read
        _, peak_all = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak_all <= 2 * size, (peak_all, size)


def test_frames_are_read_on_first_use(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "noisy.mcap"
    _noisy_run(path, 300)
    calls: list[Path] = []
    real = reader_mod.read_frames
    monkeypatch.setattr(reader_mod, "read_frames", lambda p: calls.append(p) or real(p))
    run = read_run(path)
    assert not calls
    assert len(run.frames) == 4 * 300 and len(calls) == 1
    assert len(run.frames) == 1200 and len(calls) == 1  # decoded once
    assert run.frames.log_time_ns[4] == T0_NS + 1_000_000


def test_garbage_after_the_magic_is_a_truncated_log_not_a_crash(tmp_path: Path) -> None:
    path = tmp_path / "noisy.mcap"
    _noisy_run(path, 300)
    data = path.read_bytes()
    cut = tmp_path / "garbage.mcap"
    cut.write_bytes(data[: len(data) // 2] + bytes(random.Random(1).randbytes(5000)))
    run = read_run(cut)
    assert run.truncated and 0 < len(run.state["t_s"]) <= 300


def _make_reader_digests(path: Path) -> dict[str, tuple[int, str]]:
    """The same digest built with python mcap's reader (what the compiled build's test used before)."""
    import hashlib

    from mcap.reader import make_reader

    digests: dict[str, Any] = {}
    counts: dict[str, int] = {}
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            data = message.data
            if channel.topic == "/events":
                rec = json.loads(data)
                data = json.dumps([rec["level"], rec["message"], rec["name"]]).encode()
            digests.setdefault(channel.topic, hashlib.sha256()).update(data)
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return {t: (counts[t], d.hexdigest()) for t, d in sorted(digests.items())}


def test_topic_digests_equal_python_mcaps_and_ignore_the_event_clock(tmp_path: Path) -> None:
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    for path, t_event in ((a, T0_NS + 5), (b, T0_NS + 7_000_000)):
        with RunLog(path, chunk_size=4096, threaded=False) as log:
            for i in range(800):
                log.state(T0_NS + i * 1_000_000, {"t_s": i * 1e-3, "v": i * 0.5})
            log.event(t_event, "info", "brake applied")
    digests = reader_mod.topic_digests(a)
    assert digests == _make_reader_digests(a)
    assert digests["/rig/state"][0] == 800 and digests["/events"][0] == 1
    assert reader_mod.topic_digests(b) == digests  # the event's wall clock and caller do not count
    # a run cut short: the complete chunks are digested, no exception
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(a.read_bytes()[: a.stat().st_size // 2])
    assert 0 < reader_mod.topic_digests(cut)["/rig/state"][0] < 800
