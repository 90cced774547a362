"""Interoperability with the tools rig engineers use (Debian's ``can-utils``) on a real SocketCAN bus.

The traffic is a simulated run's: the short manoeuvre in lockstep (exact DBC schedule, rigctl's loop at
1 kHz), exported from its MCAP log as a candump file (``rigctl.can.export``) and put on vcan0 by
``canplayer``, with ``candump -L`` and ``canbusload`` listening:

* what ``candump -L`` captured decodes completely with ``cantools decode drivers/rig.dbc``, frame for frame
  the run's traffic;
* ``canbusload``'s bit count (worst-case bit stuffing, its default) over the run's duration agrees with
  the DBC's worst-case load estimate (``rigctl.can.dbc.bus_load``, docs/can.md) within 10 %.

The load is computed from canbusload's per-second bit counts summed over the whole replay, divided by the
run's own duration: the figure its percentage column shows when the run is played at its recorded timing.
``canplayer`` plays the run at its recorded timing stretched ×4 (~1.1 frames/ms instead of ~4.5; the frames
and their order are the run's). (``canplayer -t -g 1``, tried before, does not pace at all: with ``-t`` it
sends the whole file at once, 12 frames/ms inside the guest, which is what made candump drop frames.)
candump runs as :class:`vcan_helpers.Candump` does: a 16 MiB receive buffer, its kernel drop counter on
(``-d``), writing into the guest's tmpfs, and ended by a sentinel frame it must have written first (stopped
at an arbitrary moment it loses what is still in its socket buffer). The capture must report no drop and
hold every frame; a replay during which the kernel counted drops is played again (at most
``vcan_helpers.ATTEMPTS`` times). (The live
two-process run is captured with candump in test_vcan_hil.py.)
"""

from __future__ import annotations

import math
import re
import subprocess
import time
from pathlib import Path

import can
import pytest
from vcan_helpers import (
    DB,
    GUARD_S,
    RUN_MESSAGES,
    VCAN0,
    Candump,
    cantools_decode,
    need_can_utils,
    needs_vcan,
    short_manoeuvre_yaml,
    tool_process,
    unless_stalled,
)

from rigctl.can.dbc import bus_load
from rigctl.can.export import export_candump
from rigctl.config import load_rig_config
from rigctl.control.manoeuvre import load_manoeuvre
from rigctl.control.runner import RunOptions, run_manoeuvre
from rigctl.runlog.reader import read_run

pytestmark = needs_vcan

BITRATE = 1_000_000
REPLAY_STRETCH = 4
"""The replay plays the run at its recorded timing × this (~1.1 frames/ms instead of ~4.5)."""
LOAD_LINE = re.compile(rf"^\s*{VCAN0}@{BITRATE}\s+(\d+)\s+(\d+)\s+(\d+)\s+(\d+)%")
DUMP_LINE = re.compile(r"^\((\d+\.\d+)\) (\S+) ([0-9A-F]{3,8})#([0-9A-F]*)( :: (\w+)\(.*\))?$")


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines() if path.exists() else []


def _wait(cond: object, what: str, guard_s: float = GUARD_S) -> None:
    deadline = time.monotonic() + guard_s
    while not cond():  # type: ignore[operator]
        if time.monotonic() > deadline:
            pytest.fail(f"gave up waiting for {what} after {guard_s:g} s")
        time.sleep(0.1)


@pytest.fixture(scope="module")
def replay(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    need_can_utils()
    d = tmp_path_factory.mktemp("canutils")
    m = load_manoeuvre(short_manoeuvre_yaml(d / "vcan-short.yaml"))
    res = run_manoeuvre(m, load_rig_config(), RunOptions(clock="lockstep", log_dir=d))
    assert res.summary["result"] == "ok", res.summary
    f = read_run(res.log_path).frames  # type: ignore[arg-type]
    msgs = [
        (
            can.Message(
                timestamp=float(f.bus_timestamp_s[i]),
                arbitration_id=int(f.arbitration_id[i]),
                is_extended_id=bool(f.extended[i]),
                dlc=int(f.dlc[i]),
                data=f.data[i],
            ),
            str(f.direction[i]),
        )
        for i in range(len(f))
    ]
    msgs.sort(key=lambda md: md[0].timestamp)
    duration_s = msgs[-1][0].timestamp - msgs[0][0].timestamp
    t0 = msgs[0][0].timestamp
    for msg, _ in msgs:  # the replay's pace: the run's own timing, REPLAY_STRETCH times slower
        msg.timestamp = t0 + (msg.timestamp - t0) * REPLAY_STRETCH
    played = d / "run.log"
    n = export_candump(msgs, played, channel=VCAN0)

    def attempt(k: int) -> dict[str, object]:
        load = d / f"canbusload-{k}.txt"
        with Candump(VCAN0, d / f"candump-{k}.log") as dump, load.open("w") as lo:
            dump.started()
            with tool_process("stdbuf", "-oL", "canbusload", f"{VCAN0}@{BITRATE}", stdout=lo):
                # canbusload prints one line a second from its start: once it has, it is listening
                _wait(lambda: any(LOAD_LINE.match(x) for x in _lines(load)), "canbusload's first line")
                out = subprocess.run(
                    ["canplayer", "-I", str(played)],
                    capture_output=True,
                    text=True,
                    timeout=GUARD_S + duration_s * REPLAY_STRETCH * 4,
                )
                assert out.returncode == 0, out.stderr
                # the replay is over once canbusload reports a second with no frames after it
                start = len(_lines(load))
                _wait(
                    lambda: any(
                        (mm := LOAD_LINE.match(x)) and mm.group(1) == "0" for x in _lines(load)[start:]
                    ),
                    "canbusload to report the bus idle",
                )
            dump.stop()  # after canbusload is stopped: it must not count the end-of-capture frame
        return {"load": load, "lines": dump.frames, "drops": dump.drops}

    # candump's own drop counter (-d) tells a reader the guest starved apart from a capture that is wrong:
    # only the first is tried again (at most vcan_helpers.ATTEMPTS times); the checks stay as they are
    got = unless_stalled(
        attempt,
        lambda r: not r["drops"],
        "candump replay",
        explained=lambda r, _watch: bool(r["drops"]),
    )
    return {"frames": n, "duration_s": duration_s, "played": played, **got}


def test_candump_capture_of_a_simulated_run_decodes_completely(replay: dict[str, object]) -> None:
    lines: list[str] = replay["lines"]  # type: ignore[assignment]
    assert not replay["drops"], replay["drops"]  # the kernel dropped none of candump's frames
    assert len(lines) == replay["frames"]
    decoded = cantools_decode(lines)
    names = set()
    for line in decoded:
        m = DUMP_LINE.match(line)
        assert m is not None and m.group(6) is not None, f"not decoded: {line}"
        assert m.group(2) == VCAN0 and DB.get_message_by_frame_id(int(m.group(3), 16)).name == m.group(6)
        names.add(m.group(6))
    # the contract of a run was on the bus: every plant node's message and rigctl's cyclic commands
    assert (
        {m.name for m in RUN_MESSAGES if "RIGCTL" not in m.senders} <= names <= {m.name for m in RUN_MESSAGES}
    )
    assert {"RIGCTL_HEARTBEAT", "VALVE_CMD", "DRIVE_CMD"} <= names
    # frame for frame what the run sent and received (IDs and payloads, in order)
    played = [ln.split(" ", 2)[2].split()[0] for ln in _lines(replay["played"])]  # type: ignore[arg-type]
    assert [ln.split(" ", 2)[2] for ln in lines] == played


def test_canbusload_agrees_with_the_dbc_worst_case_load_within_10_percent(replay: dict[str, object]) -> None:
    rows = [LOAD_LINE.match(x) for x in _lines(replay["load"])]  # type: ignore[arg-type]
    stats = [(int(m.group(1)), int(m.group(2))) for m in rows if m]
    frames = sum(fr for fr, _ in stats)
    assert frames == replay["frames"]  # canbusload counted every frame of the replay
    measured = sum(bits for _, bits in stats) / (BITRATE * float(replay["duration_s"]))  # type: ignore[arg-type]
    # the DBC's estimate for the messages of this run (no external anti-skid ECU on the bus)
    on_bus = {m.name for m in RUN_MESSAGES}
    estimate = math.fsum(m.load for m in bus_load(DB, BITRATE).messages if m.name in on_bus)
    assert measured == pytest.approx(estimate, rel=0.10), (measured, estimate)
