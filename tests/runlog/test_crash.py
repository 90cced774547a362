"""A run killed with SIGKILL leaves a log that read_run and `rigctl report` read up to the last flush."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from rigctl.runlog.reader import read_run

pytestmark = pytest.mark.slow

FLUSHED_BEFORE_KILL = 600
"""Cycles the child must report on disk before we kill it (0.6 s at 1 kHz; several 0.2 s flushes)."""


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
@pytest.mark.parametrize("process", [False, True], ids=["writer-thread", "writer-process"])
def test_sigkilled_1khz_run_is_readable_up_to_the_last_flush(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], cli: Callable[[list[str]], int], process: bool
) -> None:
    path = tmp_path / "killed.mcap"
    child = subprocess.Popen(
        [sys.executable, "-m", "rigctl.runlog.synthetic", str(path), "--paced-forever"]
        + (["--process"] if process else []),
        stdout=subprocess.PIPE,
        text=True,
    )
    assert child.stdout is not None
    flushed = 0
    try:
        for line in child.stdout:
            flushed = int(line.split()[1])
            if flushed >= FLUSHED_BEFORE_KILL:
                break
    finally:
        os.kill(child.pid, signal.SIGKILL)
        child.wait(timeout=30)
    assert child.returncode == -signal.SIGKILL
    assert flushed >= FLUSHED_BEFORE_KILL

    run = read_run(path)
    assert run.truncated
    n = len(run.state["t_s"])
    assert n >= flushed  # everything reported on disk before the kill is read back
    np.testing.assert_allclose(run.state["t_s"], np.arange(n) * 1e-3)  # a gap-free prefix of the run
    # the synthetic child logs a cycle's frames after its state: the last flushed state's may not be out yet
    assert len(run.frames) >= 6 * (flushed - 1)

    assert cli(["report", str(path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["log"] == str(path)
    assert report["overruns"] is None  # the runner's summary never got written
    assert report["t_stop_s"] is None  # the synthetic child never stops
    assert report["max_creepage"] == pytest.approx(0.002)
