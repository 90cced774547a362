"""candump export: written by python-can's writer, read back by cantools (API and CLI)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import can

from rigctl.base.paths import dbc_path
from rigctl.can.dbc import load_dbc
from rigctl.can.export import CandumpExporter, decode_candump, export_candump
from rigctl.can.faults import CAN_ERR_BUSOFF, make_error_frame


def _frames() -> list[can.Message]:
    db = load_dbc()
    m = db.get_message_by_name("VALVE_STATUS")
    out = []
    for k in range(5):
        sig = {s.name: 0 for s in m.signals} | {"Pressure": 1.5 + k, "SupplyOk": 1, "Counter": k}
        out.append(
            can.Message(
                arbitration_id=m.frame_id,
                data=m.encode(sig),
                is_extended_id=False,
                timestamp=100.0 + k * 0.002,
                channel="virtual-x",
            )
        )
    return out


def test_export_reads_back_with_cantools_api(tmp_path: Path) -> None:
    p = tmp_path / "cap.log"
    frames = [*_frames(), make_error_frame(CAN_ERR_BUSOFF, timestamp=100.02)]
    assert export_candump(frames, p, channel="vcan0") == 6
    text = p.read_text()
    assert text.splitlines()[0].startswith("(100.000000) vcan0 230#")
    assert "20000040#" in text  # the error class survives
    decoded = decode_candump(p)
    assert [name for _, name, _ in decoded] == ["VALVE_STATUS"] * 5
    assert [v["Pressure"] for _, _, v in decoded] == [1.5, 2.5, 3.5, 4.5, 5.5]


def test_export_reads_back_with_cantools_cli(tmp_path: Path) -> None:
    p = tmp_path / "cap.log"
    with CandumpExporter(p, channel="can0") as out:
        for f in _frames():
            out(f, "tx")
    assert all(line.endswith(" T") for line in p.read_text().splitlines())
    res = subprocess.run(
        [sys.executable, "-m", "cantools", "decode", "--single-line", str(dbc_path())],
        input=p.read_text(),
        capture_output=True,
        text=True,
        check=True,
    )
    lines = [ln for ln in res.stdout.splitlines() if "VALVE_STATUS" in ln]
    assert len(lines) == 5 and "Pressure: 5.5 bar" in lines[-1]
