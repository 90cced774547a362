"""The plant's lean encoder gives cantools' bytes; the lean virtual bus behaves as python-can's."""

from __future__ import annotations

import can
from can.interfaces.virtual import VirtualBus
from hypothesis import given, settings
from hypothesis import strategies as st

from rigctl.can.dbc import load_dbc
from rigctl.sim.bus import LeanVirtualBus, open_virtual_pair, unique_channel
from rigctl.sim.encode import FrameEncoder

DB = load_dbc()
PLANT_MESSAGES = [m for m in DB.messages if "RIGCTL" not in m.senders]


def _value(sig, draw):  # type: ignore[no-untyped-def]
    lo, hi = float(sig.minimum), float(sig.maximum)
    if sig.scale == 1 and sig.offset == 0:
        return draw(st.integers(int(lo), int(hi)))
    raw = draw(st.integers(round((lo - sig.offset) / sig.scale), round((hi - sig.offset) / sig.scale)))
    return raw * sig.scale + sig.offset


@st.composite
def message_and_values(draw):  # type: ignore[no-untyped-def]
    msg = draw(st.sampled_from(PLANT_MESSAGES))
    return msg, {sig.name: _value(sig, draw) for sig in msg.signals}


@settings(max_examples=300, deadline=None)
@given(message_and_values())
def test_frame_encoder_bytes_equal_cantools(mv) -> None:  # type: ignore[no-untyped-def]
    msg, values = mv
    assert FrameEncoder(msg).encode(values) == msg.encode(values, scaling=True, padding=False, strict=False)


def test_frame_encoder_falls_back_on_values_bitstruct_refuses() -> None:
    msg = DB.get_message_by_name("WHEEL_ENC")
    values = {s.name: 0 for s in msg.signals}
    values["Count"] = 12.0  # a float where an int is needed
    assert FrameEncoder(msg).encode(values) == msg.encode(values, strict=False)


def test_lean_bus_talks_to_a_stock_virtual_bus_and_copies_per_receiver() -> None:
    ch = unique_channel("test")
    lean = LeanVirtualBus(channel=ch, preserve_timestamps=True)
    a = VirtualBus(channel=ch, preserve_timestamps=True)
    b = VirtualBus(channel=ch, preserve_timestamps=True)
    try:
        sent = can.Message(timestamp=1.25, arbitration_id=0x200, data=b"\x01\x02", is_extended_id=False)
        lean.send(sent)
        ra, rb = a.recv(0), b.recv(0)
        assert ra is not None and rb is not None
        assert ra.timestamp == 1.25 and bytes(ra.data) == b"\x01\x02" and ra.is_rx
        ra.data[0] = 0xFF  # one receiver's copy is its own
        assert rb.data[0] == 1 and sent.data[0] == 1
        a.send(can.Message(timestamp=2.0, arbitration_id=0x18, data=b"\x00", is_extended_id=False))
        got = lean.recv(0)
        assert got is not None and got.arbitration_id == 0x18 and got.timestamp == 2.0
        assert lean.recv(0) is None and lean.recv_nowait() is None
    finally:
        for bus in (lean, a, b):
            bus.shutdown()


def test_send_owned_hands_over_to_the_first_receiver_and_copies_for_others() -> None:
    plant, rigctl = open_virtual_pair(single_thread=True)
    extra = LeanVirtualBus(channel=plant.channel_id, preserve_timestamps=True)
    try:
        msg = can.Message(timestamp=0.5, arbitration_id=0x210, data=b"\x07", is_extended_id=False)
        plant.send_owned(msg)
        r1, r2 = rigctl.recv_nowait(), extra.recv(0)
        assert r1 is msg and r2 is not None and r2 is not msg and bytes(r2.data) == b"\x07"
        assert plant.recv_nowait() is None  # not reflected to the sender
    finally:
        for bus in (plant, rigctl, extra):
            bus.shutdown()


def test_recv_nowait_applies_filters() -> None:
    plant, rigctl = open_virtual_pair()
    try:
        rigctl.set_filters([{"can_id": 0x100, "can_mask": 0x7FF, "extended": False}])
        plant.send(can.Message(arbitration_id=0x200, data=b"", is_extended_id=False))
        plant.send(can.Message(arbitration_id=0x100, data=b"", is_extended_id=False))
        got = rigctl.recv_nowait()
        assert got is not None and got.arbitration_id == 0x100
        assert rigctl.recv_nowait() is None
    finally:
        plant.shutdown()
        rigctl.shutdown()


def test_data_frame_is_the_message_the_constructor_builds() -> None:
    from rigctl.sim.bus import data_frame

    a = data_frame(1.5, 0x210, b"\x01\x02\x03", dlc=3, channel="c", is_rx=False)
    b = can.Message(
        timestamp=1.5,
        arbitration_id=0x210,
        data=b"\x01\x02\x03",
        dlc=3,
        is_extended_id=False,
        channel="c",
        is_rx=False,
        check=False,
    )
    assert all(getattr(a, f) == getattr(b, f) for f in can.Message.__slots__ if f != "__weakref__")
    assert a.equals(b, timestamp_delta=None) and isinstance(a.data, bytearray)
