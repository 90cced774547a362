"""Logging faults (issue 11): a full disk or a writer that falls behind never reaches the control side, the
first error is kept and reported once, and nothing piles up in memory afterwards."""

from __future__ import annotations

import logging
import time
from pathlib import Path

import can
import pytest

from rigctl.base.errors import RigctlError
from rigctl.runlog import writer as writer_mod
from rigctl.runlog.loghandler import EventHandler
from rigctl.runlog.reader import read_run
from rigctl.runlog.synthetic import SyntheticRun
from rigctl.runlog.writer import RunLog

T0_NS = 1_700_000_000_000_000_000
MODES = [(True, False), (False, False), (True, True), (False, True)]
IDS = ["thread", "inline", "process-thread", "process-inline"]


def _feed(log: RunLog, cycles: int) -> None:
    spec = SyntheticRun(v0_mps=1e6, decel_mps2=1.0)
    for i, (state, truth) in enumerate(spec.cycles()):
        if i >= cycles:
            break
        t_ns = T0_NS + i * 1_000_000
        log.truth(t_ns, truth)
        log.frame(t_ns, can.Message(arbitration_id=0x101, data=bytes(8), timestamp=i * 1e-3), "rx")
        log.state(t_ns, state)


@pytest.mark.parametrize(("threaded", "process"), MODES, ids=IDS)
def test_disk_full_is_one_error_then_items_are_dropped(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, threaded: bool, process: bool
) -> None:
    monkeypatch.setattr(writer_mod, "DISK_FULL_AFTER_BYTES", 20_000)
    errors: list[str] = []
    path = tmp_path / "full.mcap"
    log = RunLog(
        path, threaded=threaded, process=process, flush_s=0.0, on_error=errors.append, max_queue=5000
    )
    # 3000 items (within the queue's bound), ~0.1 MB compressed: past the simulated disk's 20 kB
    _feed(log, 1000)
    give_up = time.monotonic() + 60.0  # a guard against a writer that never reports, not a timing assertion
    while log.error is None and time.monotonic() < give_up:
        log.state(T0_NS, {"t_s": 0.0})  # lets an inline writer write
        time.sleep(0.01)
    assert log.error is not None and "No space left on device" in log.error
    _feed(log, 20_000)  # after the error: dropped, never piled up beyond the queue's bound
    log.summary({"result": "ok"})
    log.close(raise_on_error=False)  # never raises into the caller here
    assert errors == [log.error]  # reported once
    assert log.dropped > 0
    assert log.max_queue_depth <= 5000
    with pytest.raises(RigctlError, match="No space left"):
        log.close()  # the default close still raises it
    run = read_run(path)  # what made it to disk before the disk filled up is readable
    assert run.truncated
    assert 0 < len(run.state.get("t_s", ())) < 20_000


def test_a_full_queue_drops_new_items_and_reports_it(tmp_path: Path) -> None:
    errors: list[str] = []
    log = RunLog(tmp_path / "q.mcap", threaded=False, max_queue=10, on_error=errors.append)
    for i in range(100):
        log.truth(T0_NS + i, {"t_s": i * 1e-3})  # truth records alone never trigger an inline write
    assert log.queue_depth == 10
    assert log.dropped == 90
    assert errors and "queue full" in errors[0]
    log.close(raise_on_error=False)
    assert len(read_run(tmp_path / "q.mcap").truth["t_s"]) == 10


def test_a_dead_writer_process_is_an_error_not_a_hang(tmp_path: Path) -> None:
    errors: list[str] = []
    log = RunLog(tmp_path / "dead.mcap", threaded=False, process=True, on_error=errors.append)
    assert log._child is not None
    log._child.kill()
    log._child.wait()
    _feed(log, 3000)  # sends into a closed pipe: BrokenPipeError, kept
    log.close(raise_on_error=False)
    assert log.error is not None and errors


@pytest.mark.parametrize(("threaded", "process"), MODES, ids=IDS)
def test_python_logging_records_go_to_events(tmp_path: Path, threaded: bool, process: bool) -> None:
    path = tmp_path / "logging.mcap"
    log = RunLog(path, threaded=threaded, process=process)
    log.capture_logging(lambda: T0_NS + 5)
    logging.getLogger("can.interfaces.test").warning("bus %s went quiet", "can0")
    logging.getLogger("rigctl.test").error("boom", exc_info=ValueError("bad"))
    logging.getLogger("rigctl.test").debug("not at the logger's level: not logged")
    log.close()
    logging.getLogger("can").warning("after close: not in the log")
    events = read_run(path).events
    assert [(e.name, e.level, e.message) for e in events] == [
        ("can.interfaces.test", 3, "bus can0 went quiet"),
        ("rigctl.test", 4, "boom: ValueError('bad')"),
    ]
    assert all(e.log_time_ns == T0_NS + 5 for e in events)
    assert not any(isinstance(h, EventHandler) for h in logging.getLogger().handlers)
