"""RigHardware's device table: routing, validation channels and readings derive from it, by name."""

from __future__ import annotations

import dataclasses

import pytest

from rigctl.can.calibration import Calibration
from rigctl.can.dbc import RIGCTL_NODE, load_dbc
from rigctl.drivers import hardware
from rigctl.drivers.hardware import DEVICES, RigHardware, RigReadings
from rigctl.sim.bus import open_virtual_pair

DB = load_dbc()


@pytest.fixture
def hw():  # type: ignore[no-untyped-def]
    other, bus = open_virtual_pair()
    h = RigHardware(bus, calibration=Calibration(), dbc=DB)
    yield h
    h.close()
    other.shutdown()


def test_every_row_has_its_reading_field_and_attribute(hw: RigHardware) -> None:
    names = [f.name for f in dataclasses.fields(RigReadings)]
    assert names[1:-2] == [row.field for row in DEVICES]
    for row in DEVICES:
        assert getattr(hw, row.field) is hw.devices[row.field]


def test_every_received_message_is_routed_and_validated(hw: RigHardware) -> None:
    received = {m.frame_id for m in DB.messages if RIGCTL_NODE not in m.senders}
    assert set(hw._route) >= received
    # the external WSP ECU's frames count only in a run that expects the ECU (drivers/wsp_ecu.py)
    ecu = {m.frame_id for m in DB.messages if "WSP_ECU" in m.senders}
    assert {ch.frame_id for ch in hw.rx_channels()} == received - ecu
    hw.ecu.expected = True
    assert {ch.frame_id for ch in hw.rx_channels()} == received


def test_readings_are_built_by_name(hw: RigHardware) -> None:
    r = hw.read(0.0)
    for row in DEVICES:
        assert type(getattr(r, row.field)).__name__.endswith("Reading")
    assert [name for name, _ in r.devices()] == [row.label for row in DEVICES]
    assert r.wheel is not r.roller and r.force is hw.force.reading(0.0)
    assert not r.all_valid  # nothing received yet


def test_a_row_without_its_field_fails_loudly(monkeypatch: pytest.MonkeyPatch) -> None:
    extra = hardware.DeviceRow("brake_temp", "brake_temperature", DEVICES[0].build)
    monkeypatch.setattr(hardware, "DEVICES", (*DEVICES, extra))
    with pytest.raises(TypeError, match="disagree"):
        hardware._device_fields()
