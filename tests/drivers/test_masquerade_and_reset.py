"""Masquerade (frames on rigctl's own TX IDs from another sender), the e-stop latch reset request, and the
SAFETY_ESTOP exhaust / reset-refused bits in the safety reading."""

from __future__ import annotations

import can
import pytest

from rigctl.can.bus import consumed_frame_ids, watched_frame_ids
from rigctl.can.calibration import Calibration
from rigctl.can.dbc import RIGCTL_NODE, load_dbc
from rigctl.drivers.hardware import RigCommand, RigHardware
from rigctl.sim.bus import open_virtual_pair

DB = load_dbc()
OWN = {m.frame_id for m in DB.messages if RIGCTL_NODE in m.senders}


@pytest.fixture
def pair():  # type: ignore[no-untyped-def]
    other, bus = open_virtual_pair()
    hw = RigHardware(bus, calibration=Calibration(), dbc=DB)
    yield hw, other
    hw.close()
    other.shutdown()


def _send(bus: can.BusABC, name: str, **values: float) -> None:
    m = DB.get_message_by_name(name)
    data = m.encode({s.name: 0 for s in m.signals} | values)
    bus.send(can.Message(arbitration_id=m.frame_id, data=data, is_extended_id=False))


def test_kernel_filters_let_rigctl_see_its_own_ids() -> None:
    ids = watched_frame_ids(DB)
    assert set(ids) >= OWN and set(consumed_frame_ids(DB)) <= set(ids)
    assert {0x100, 0x110, 0x018, 0x120} <= OWN


def test_rigctl_s_own_frames_are_not_a_masquerade(pair) -> None:  # type: ignore[no-untyped-def]
    hw, other = pair
    for k in range(50):
        hw.write(RigCommand(pressure_cmd_bar=3.0), k * 1e-3)
        r = hw.read(k * 1e-3)
    hw.request_estop_reset(0.05)
    r = hw.read(0.051)
    assert r.bus.masquerade_frames == 0 and r.bus.ok
    assert other.recv(0) is not None  # they did go out


@pytest.mark.parametrize("name", ["VALVE_CMD", "DRIVE_CMD", "RIGCTL_HEARTBEAT", "RIGCTL_ESTOP_RESET"])
def test_a_frame_on_an_own_id_is_a_masquerade_in_the_next_reading(pair, name: str) -> None:  # type: ignore[no-untyped-def]
    hw, other = pair
    assert hw.read(0.0).bus.ok
    _send(other, name)
    r = hw.read(0.001)
    fid = DB.get_message_by_name(name).frame_id
    assert r.bus.masquerade_frames == 1 and r.bus.masquerade_ids == (fid,) and not r.bus.ok
    assert name in r.bus.last_error and r.bus.unknown_ids == 0
    _send(other, name)
    r = hw.read(0.002)
    assert r.bus.masquerade_frames == 2 and r.bus.masquerade_ids == (fid,)
    assert r.bus.as_dict()["masquerade_ids"] == (fid,)


def test_request_estop_reset_sends_the_reset_with_a_rolling_counter(pair) -> None:  # type: ignore[no-untyped-def]
    hw, other = pair
    msg = DB.get_message_by_name("RIGCTL_ESTOP_RESET")
    for k in range(3):
        assert hw.request_estop_reset(k * 0.1)
    got = []
    while (m := other.recv(0)) is not None:
        if m.arbitration_id == msg.frame_id:
            got.append(msg.decode(m.data))
    assert [g["Counter"] for g in got] == [0, 1, 2] and all(g["Reset"] == 1 for g in got)


def test_safety_reading_decodes_exhaust_and_reset_refused(pair) -> None:  # type: ignore[no-untyped-def]
    hw, other = pair
    _send(other, "SAFETY_ESTOP", EstopActive=1, SrcButton=1, ExhaustOpen=1, ResetRefused=1, Counter=0)
    r = hw.read(0.001).safety
    assert r.estop and r.exhaust_open and r.reset_refused and r.sources.button and not r.counter_fault
    _send(other, "SAFETY_ESTOP", Counter=1)
    r = hw.read(0.002).safety
    assert not (r.estop or r.exhaust_open or r.reset_refused)


def test_an_estop_frame_is_not_hidden_by_a_later_frame_of_the_same_read(pair) -> None:  # type: ignore[no-untyped-def]
    """Several SAFETY_ESTOP frames in one read (a second sender interleaving "no e-stop", or the chain's own
    frames bunched after a stall): the one that asserts the e-stop is seen, not only the last."""
    hw, other = pair
    _send(other, "SAFETY_ESTOP", EstopActive=1, SrcButton=1, Counter=0)
    _send(other, "SAFETY_ESTOP", EstopActive=0, Counter=1)
    r = hw.read(0.001).safety
    assert r.estop and r.sources.button
    _send(other, "SAFETY_ESTOP", EstopActive=0, Counter=2)  # the next read: really released
    assert not hw.read(0.002).safety.estop
