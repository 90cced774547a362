"""Every writer mode (thread, inline, child process fed by a thread or inline) writes the same file, flushed as
it goes."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from rigctl.base.errors import RigctlError
from rigctl.runlog.reader import Run, read_run
from rigctl.runlog.synthetic import SyntheticRun, write_log
from rigctl.runlog.writer import RunLog

T0_NS = 1_700_000_000_000_000_000


def test_inline_and_threaded_logs_hold_the_same_run(tmp_path: Path) -> None:
    spec = SyntheticRun(v0_mps=2.0, decel_mps2=4.0, lock_from_s=0.1, lock_to_s=0.2)
    runs = []
    for threaded, process in ((True, False), (False, False), (True, True), (False, True)):
        path = tmp_path / f"{threaded}-{process}.mcap"
        write_log(path, spec, T0_NS, summary={"overruns": 0}, threaded=threaded, process=process)
        runs.append(read_run(path))
    a = runs[0]
    for b in runs[1:]:
        _assert_same_run(a, b)


def _assert_same_run(a: Run, b: Run) -> None:
    assert not a.truncated and not b.truncated
    for cols_a, cols_b in (
        (a.state, b.state),
        (a.truth, b.truth),
        (a.control["synthetic"], b.control["synthetic"]),
    ):
        assert cols_a.keys() == cols_b.keys()
        for key in cols_a:
            np.testing.assert_array_equal(cols_a[key], cols_b[key])
    for field in dataclasses.fields(a.frames):
        va, vb = getattr(a.frames, field.name), getattr(b.frames, field.name)
        assert list(va) == list(vb), field.name
    assert [(e.log_time_ns, e.message) for e in a.events] == [(e.log_time_ns, e.message) for e in b.events]
    assert a.metadata == b.metadata and a.summary == b.summary == {"overruns": 0}
    assert a.schemas == b.schemas


def test_inline_log_is_on_disk_before_close(tmp_path: Path) -> None:
    path = tmp_path / "inline.mcap"
    log = RunLog(path, threaded=False, flush_s=0.0)
    for i, (state, truth) in enumerate(SyntheticRun(v0_mps=1.0, decel_mps2=5.0).cycles()):
        log.truth(T0_NS + i * 1_000_000, truth)
        log.state(T0_NS + i * 1_000_000, state)
    assert log.states_flushed > 0 and log.messages_written > 0
    on_disk = read_run(path)  # no footer yet: read like a killed run
    assert on_disk.truncated and len(on_disk.state["t_s"]) == log.states_flushed
    log.close()
    assert len(read_run(path).state["t_s"]) == i + 1
    assert log.writer_cpu_s > 0


def test_an_inline_write_failure_is_raised_at_close_not_in_the_loop(tmp_path: Path) -> None:
    log = RunLog(tmp_path / "bad.mcap", threaded=False)
    assert log._enc is not None
    log._enc.file.close()  # every write now fails
    for i in range(200):
        log.state(T0_NS + i, {"t_s": i * 1e-3})  # must not raise into the control loop
    with pytest.raises(RigctlError, match="writing failed"):
        log.close()
