"""The lean virtual bus behaves as python-can's virtual bus, through BusABC's public interface only."""

from __future__ import annotations

import can
import pytest

from rigctl.sim.bus import LeanVirtualBus, open_virtual_pair, unique_channel


def test_lean_bus_copies_per_receiver() -> None:
    ch = unique_channel("test")
    lean = LeanVirtualBus(channel=ch, preserve_timestamps=True)
    a = LeanVirtualBus(channel=ch, preserve_timestamps=True)
    b = LeanVirtualBus(channel=ch, preserve_timestamps=True)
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
        assert lean.recv(0) is None and a.recv(0) is None
    finally:
        for bus in (lean, a, b):
            bus.shutdown()


def test_send_owned_many_hands_over_to_the_first_receiver_and_copies_for_others() -> None:
    plant, rigctl = open_virtual_pair(single_thread=True)
    extra = LeanVirtualBus(channel=plant.channel_id, preserve_timestamps=True)
    try:
        msg = can.Message(timestamp=0.5, arbitration_id=0x210, data=b"\x07", is_extended_id=False)
        plant.send_owned_many([msg])
        r1, r2 = rigctl.recv(0), extra.recv(0)
        assert r1 is msg and r2 is not None and r2 is not msg and bytes(r2.data) == b"\x07"
        assert plant.recv(0) is None  # not reflected to the sender
    finally:
        for bus in (plant, rigctl, extra):
            bus.shutdown()


def test_recv_zero_applies_filters() -> None:
    plant, rigctl = open_virtual_pair()
    try:
        rigctl.set_filters([{"can_id": 0x100, "can_mask": 0x7FF, "extended": False}])
        plant.send(can.Message(arbitration_id=0x200, data=b"", is_extended_id=False))
        plant.send(can.Message(arbitration_id=0x100, data=b"", is_extended_id=False))
        got = rigctl.recv(0)
        assert got is not None and got.arbitration_id == 0x100
        assert rigctl.recv(0) is None
    finally:
        plant.shutdown()
        rigctl.shutdown()


def test_filled_frames_are_the_message_the_constructor_builds() -> None:
    """plain_data_frame, the receivers' copies and LeanVirtualBus.send's inlined copy of the same lines all
    give the constructor's message."""
    from rigctl.sim.bus import _copy, plain_data_frame

    a = plain_data_frame(1.5, 0x210, b"\x01\x02\x03", 3, False)
    b = can.Message(
        timestamp=1.5, arbitration_id=0x210, data=b"\x01\x02\x03", dlc=3, is_extended_id=False, check=False
    )
    c = _copy(b, "c", 1.5)
    fields = [f for f in can.Message.__slots__ if f != "__weakref__"]
    assert all(getattr(a, f) == getattr(b, f) for f in fields)
    assert all(getattr(c, f) == getattr(b, f) for f in fields if f != "channel") and c.channel == "c"
    assert a.equals(b, timestamp_delta=None) and isinstance(a.data, bytearray) and c.data is not b.data
    tx, rx = open_virtual_pair()
    try:
        tx.send(b)  # LeanVirtualBus.send inlines the same lines
        d = rx.recv(0)
        assert d is not None and d.data is not b.data and d.channel == tx.channel_id and d.is_rx
        assert all(getattr(d, f) == getattr(b, f) for f in fields if f not in ("channel", "is_rx"))
    finally:
        tx.shutdown()
        rx.shutdown()


def test_blocking_recv_wakes_on_a_frame_from_another_thread() -> None:
    import threading

    plant, rigctl = open_virtual_pair()
    try:
        t = threading.Timer(0.05, lambda: plant.send(can.Message(arbitration_id=0x42, is_extended_id=False)))
        t.start()
        got = rigctl.recv(5.0)
        t.join()
        assert got is not None and got.arbitration_id == 0x42
        assert rigctl.recv(0.01) is None  # times out with nothing pending
    finally:
        plant.shutdown()
        rigctl.shutdown()


def test_receive_own_messages_and_closed_bus() -> None:
    ch = unique_channel("test")
    own = LeanVirtualBus(channel=ch, receive_own_messages=True, preserve_timestamps=True)
    other = LeanVirtualBus(channel=ch)
    try:
        own.send(can.Message(timestamp=3.0, arbitration_id=0x10, is_extended_id=False))
        mine, theirs = own.recv(0), other.recv(0)
        assert mine is not None and not mine.is_rx and mine.timestamp == 3.0
        assert theirs is not None and theirs.is_rx and theirs.timestamp == 3.0  # the sender preserves
        other.send(can.Message(timestamp=3.0, arbitration_id=0x11, is_extended_id=False))
        got = own.recv(0)
        assert got is not None and got.timestamp != 3.0  # a sender without preserve_timestamps stamps it
    finally:
        other.shutdown()
        own.shutdown()
    with pytest.raises(can.CanOperationError, match="closed"):
        own.send(can.Message(arbitration_id=0x10))
    with pytest.raises(can.CanOperationError, match="closed"):
        own.recv(0)


def test_uses_only_bus_abc() -> None:
    """No python-can interface internals: the class is a BusABC and nothing else of python-can's."""
    import inspect

    import rigctl.sim.bus as mod

    assert LeanVirtualBus.__mro__[1:] == can.BusABC.__mro__
    src = inspect.getsource(mod)
    assert "from can.interfaces" not in src and "import can.interfaces" not in src


def test_collect_due_builds_the_frames_plain_data_frame_builds() -> None:
    """SimNode.collect_due fills the Message slots inline (a commented hot-path copy of plain_data_frame):
    every frame it builds equals plain_data_frame's for the same timestamp, ID and payload."""
    from rigctl.config import load_rig_config
    from rigctl.sim.bus import plain_data_frame
    from rigctl.sim.plant import SimPlant
    from rigctl.sim.scenario import load_scenario

    plant_bus, rigctl_bus = open_virtual_pair(single_thread=True)
    try:
        plant = SimPlant(load_rig_config(), load_scenario(), plant_bus, mass_kg=96.0, initial_speed_mps=5.0)
        plant.advance_to(0.2)
        frames = []
        while (m := rigctl_bus.recv(0)) is not None:
            frames.append(m)
        assert len(frames) > 100
        fields = [f for f in can.Message.__slots__ if f not in ("__weakref__", "channel")]
        for m in frames:
            ref = plain_data_frame(m.timestamp, m.arbitration_id, bytes(m.data), m.dlc, m.is_extended_id)
            assert all(getattr(m, f) == getattr(ref, f) for f in fields)
    finally:
        rigctl_bus.shutdown()
        plant_bus.shutdown()
