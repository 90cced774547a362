"""Bus faults: error frames decoded into BusHealth, ENOBUFS on send, a bus that disappears, open_bus."""

from __future__ import annotations

import errno
import itertools

import can
import pytest

from rigctl.base.errors import BusError
from rigctl.can.bus import consumed_frame_ids, filters_for, open_bus
from rigctl.can.calibration import Calibration
from rigctl.can.config import BusConfig
from rigctl.can.dbc import load_dbc
from rigctl.can.faults import (
    CAN_ERR_ACK,
    CAN_ERR_BUSOFF,
    CAN_ERR_CNT,
    CAN_ERR_CRTL,
    CAN_ERR_CRTL_ACTIVE,
    CAN_ERR_CRTL_RX_PASSIVE,
    CAN_ERR_CRTL_TX_WARNING,
    CAN_ERR_LOSTARB,
    CAN_ERR_RESTARTED,
    BusHealth,
    decode_error_frame,
    make_error_frame,
)
from rigctl.drivers.hardware import RigCommand, RigHardware

_ids = itertools.count()


def _virtual() -> BusConfig:
    return BusConfig(interface="virtual", channel=f"rigctl-faults-{next(_ids)}")


def test_decode_error_frame_classes() -> None:
    info = decode_error_frame(
        make_error_frame(CAN_ERR_CRTL | CAN_ERR_CNT, bytes([0, CAN_ERR_CRTL_RX_PASSIVE, 0, 0, 0, 0, 130, 7]))
    )
    assert info.error_passive and not info.bus_off and info.tx_error_count == 130 and info.rx_error_count == 7
    assert "error-passive" in info.describe()
    assert decode_error_frame(make_error_frame(CAN_ERR_BUSOFF)).bus_off


def test_health_tracks_bus_off_passive_and_recovery() -> None:
    h = BusHealth()
    h.on_error_frame(make_error_frame(CAN_ERR_CRTL, bytes([0, CAN_ERR_CRTL_TX_WARNING] + [0] * 6)))
    assert h.error_warning and h.ok
    h.on_error_frame(make_error_frame(CAN_ERR_CRTL, bytes([0, CAN_ERR_CRTL_RX_PASSIVE] + [0] * 6)))
    assert h.error_passive and h.error_passive_events == 1
    h.on_error_frame(make_error_frame(CAN_ERR_BUSOFF))
    assert h.bus_off and not h.ok and h.bus_off_events == 1
    h.on_error_frame(make_error_frame(CAN_ERR_RESTARTED))
    assert not h.bus_off and h.restarts == 1
    h.on_error_frame(make_error_frame(CAN_ERR_CRTL, bytes([0, CAN_ERR_CRTL_ACTIVE] + [0] * 6)))
    assert not h.error_passive and not h.error_warning
    h.on_error_frame(make_error_frame(CAN_ERR_LOSTARB | CAN_ERR_ACK))
    assert h.lost_arbitration == 1 and h.no_ack == 1 and h.error_frames == 6
    assert "lost-arbitration" in h.last_error


def test_error_frames_through_the_bus_reach_health() -> None:
    cfg = _virtual()
    hw = RigHardware(open_bus(cfg), calibration=Calibration())
    nodes = open_bus(cfg, filters=[])
    try:
        nodes.send(make_error_frame(CAN_ERR_BUSOFF))
        r = hw.read(0.0)
        assert r.bus.bus_off and not r.bus.ok and r.bus.error_frames == 1 and r.bus.unknown_ids == 0
    finally:
        hw.close()
        nodes.shutdown()


class _FullQueueBus(can.BusABC):
    """A bus whose transmit queue is full (SocketCAN returns ENOBUFS at once) or that has gone away."""

    def __init__(self, send_errno: int | None = errno.ENOBUFS, recv_errno: int | None = None) -> None:
        self.send_errno = send_errno
        self.recv_errno = recv_errno
        self.sent: list[can.Message] = []
        super().__init__(channel="stub")

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.send_errno is not None:
            raise can.CanOperationError("Failed to transmit: No buffer space available", self.send_errno)
        self.sent.append(msg)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self.recv_errno is not None:
            raise can.CanOperationError("Failed to receive: Network is down", self.recv_errno)
        return None, False


def test_enobufs_counted_not_raised_and_retried() -> None:
    bus = _FullQueueBus()
    hw = RigHardware(bus, calibration=Calibration())
    hw.write(RigCommand(pressure_cmd_bar=3.0), 0.0)
    assert hw.health.tx_buffer_full == 3 and hw.health.ok and "ENOBUFS" in hw.health.last_error
    bus.send_errno = None
    hw.write(RigCommand(pressure_cmd_bar=3.0), 0.0005)  # not yet due by schedule, but due since unsent
    assert {m.arbitration_id for m in bus.sent} == {0x100, 0x110, 0x018}
    assert hw.valve.tx.counter == 1  # counters advance only for frames that went out


def test_bus_gone_on_send_and_receive() -> None:
    bus = _FullQueueBus(send_errno=errno.ENETDOWN, recv_errno=errno.ENODEV)
    hw = RigHardware(bus, calibration=Calibration())
    r = hw.read(0.0)
    assert r.bus.bus_gone and not r.bus.ok and r.bus.rx_errors == 1
    hw.write(RigCommand(), 0.0)
    assert hw.health.tx_errors == 3


def test_closed_virtual_bus_is_bus_gone() -> None:
    bus = open_bus(_virtual())
    hw = RigHardware(bus, calibration=Calibration())
    bus.shutdown()
    assert hw.read(0.0).bus.bus_gone


def test_open_bus_errors_name_interface() -> None:
    with pytest.raises(BusError, match="nosuch/x"):
        open_bus(BusConfig(interface="nosuch", channel="x"))


def test_consumed_ids_and_filters() -> None:
    ids = consumed_frame_ids(load_dbc())
    assert 0x100 not in ids and 0x200 in ids and 0x701 in ids
    assert filters_for([0x200]) == [{"can_id": 0x200, "can_mask": 0x7FF, "extended": False}]


def test_open_bus_ignores_python_can_config_files(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CAN_INTERFACE", "nosuch")
    monkeypatch.setenv("CAN_CHANNEL", "elsewhere")
    bus = open_bus(_virtual())
    try:
        assert bus.channel_info.startswith("Virtual bus channel rigctl-faults-")
    finally:
        bus.shutdown()


def test_snapshot_copies_every_field() -> None:
    """snapshot() is written out field by field (speed): each field, changed alone, shows in the copy in its
    own place, and the copy is independent of the live object (its error list included)."""
    import dataclasses

    for f in dataclasses.fields(BusHealth):
        h = BusHealth()
        old = getattr(h, f.name)
        new: object = (
            ["x"]
            if f.name == "last_errors"
            else "x"
            if f.name == "last_error"
            else (not old if isinstance(old, bool) else 1234)
        )
        setattr(h, f.name, new)
        s = h.snapshot()
        assert s == h and s is not h and getattr(s, f.name) == new, f.name
    h = BusHealth(frames_rx=5, last_errors=["a"])
    s = h.snapshot()
    h.frames_rx += 1
    h.note("more")
    assert s.frames_rx == 5 and s.last_errors == ["a"]


def test_snapshot_is_the_generated_copy_where_the_class_is_plain() -> None:
    """Pure Python: ``snapshot`` is the copy generated from the fields (``object.__new__`` and slot stores),
    and it equals what the constructor-based copy gives, its error list a new list."""
    from rigctl.base.build import compiled_modules
    from rigctl.can import faults

    if "rigctl.can.faults" in compiled_modules():  # pragma: no cover - never compiled today
        return
    assert faults._SNAPSHOT is not None and BusHealth.snapshot is faults._SNAPSHOT
    h = BusHealth(frames_rx=7, masquerade_ids=(0x10,), last_unknown_id=3, last_errors=["a", "b"])
    s = h.snapshot()
    assert type(s) is BusHealth and s == h and s.last_errors is not h.last_errors
