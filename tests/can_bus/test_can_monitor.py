"""rigctl monitor: the BusMonitor model on plain frames, and the CLI's --json snapshot and --candump export."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import can
import pytest

from rigctl.can.dbc import load_dbc
from rigctl.can.export import decode_candump
from rigctl.can.faults import CAN_ERR_BUSOFF, make_error_frame
from rigctl.can.monitor import BusMonitor
from rigctl.cli.main import main

DB = load_dbc()


def _frame(name: str, counter: int, **values: float) -> can.Message:
    m = DB.get_message_by_name(name)
    sig = {s.name: 0 for s in m.signals} | values | {"Counter": counter % 16}
    return can.Message(arbitration_id=m.frame_id, data=m.encode(sig), is_extended_id=False)


def test_monitor_counts_rates_errors() -> None:
    mon = BusMonitor(DB)
    for k in range(100):
        mon.feed(_frame("WHEEL_ENC", k if k < 50 else k + 3, Count=k), k * 0.001)
    mon.feed(can.Message(arbitration_id=0x7AB, data=b"", is_extended_id=False), 0.05)
    mon.feed(make_error_frame(CAN_ERR_BUSOFF), 0.06)
    snap = mon.snapshot(0.1)
    w = snap["messages"]["WHEEL_ENC"]
    assert w["frames"] == 100 and w["counter_errors"] == 1 and w["last"]["Count"] == 99
    assert w["rate_hz"] == pytest.approx(1000.0) and w["expected_hz"] == 1000.0
    assert snap["unknown_ids"] == {"0x7AB": 1} and snap["bus"]["bus_off"] and not snap["bus"]["ok"]
    assert snap["bus_load"] == pytest.approx(100 * 135 / 0.1 / 1e6 + 55 / 0.1 / 1e6)
    json.dumps(snap)  # JSON-ready


def test_monitor_cli_json_and_candump(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    channel = "rigctl-monitor-cli-test"
    stop = threading.Event()

    def nodes() -> None:
        bus = can.Bus(interface="virtual", channel=channel, ignore_config=True)
        k = 0
        while not stop.is_set():
            bus.send(_frame("VALVE_STATUS", k, Pressure=2.5, SupplyOk=1))
            k += 1
            time.sleep(0.002)
        bus.shutdown()

    th = threading.Thread(target=nodes, daemon=True)
    th.start()
    dump = tmp_path / "mon.log"
    try:
        rc = main(
            [
                "monitor",
                "--interface",
                "virtual",
                "--channel",
                channel,
                "--duration",
                "0.3",
                "--json",
                "--candump",
                str(dump),
            ]
        )
    finally:
        stop.set()
        th.join(2.0)
    assert rc == 0
    snap = json.loads(capsys.readouterr().out)  # nothing but the JSON on stdout
    v = snap["messages"]["VALVE_STATUS"]
    assert v["frames"] > 0 and v["counter_errors"] == 0 and v["last"]["Pressure"] == 2.5
    decoded = decode_candump(dump)
    assert len(decoded) == v["frames"] and all(name == "VALVE_STATUS" for _, name, _ in decoded)
