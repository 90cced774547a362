"""Bus-level faults, surfaced and counted, never swallowed.

python-can's ``BusABC.state`` is not implemented for SocketCAN, so the controller's state comes from the
error frames the kernel sends (``linux/can/error.h``): the error class is in the frame's ID, details in the
data bytes. Send and receive failures arrive as ``can.CanOperationError`` carrying the errno: ENOBUFS when
the transmit queue is full (returned at once), ENETDOWN / ENODEV / ENXIO when the interface went away.
"""

from __future__ import annotations

import errno
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any, cast

import can

from rigctl.base.slots import plain_slots

# Error classes (can_id of an error frame), linux/can/error.h
CAN_ERR_TX_TIMEOUT = 0x001
CAN_ERR_LOSTARB = 0x002
CAN_ERR_CRTL = 0x004
CAN_ERR_PROT = 0x008
CAN_ERR_TRX = 0x010
CAN_ERR_ACK = 0x020
CAN_ERR_BUSOFF = 0x040
CAN_ERR_BUSERROR = 0x080
CAN_ERR_RESTARTED = 0x100
CAN_ERR_CNT = 0x200
# data[1] of CAN_ERR_CRTL
CAN_ERR_CRTL_RX_OVERFLOW = 0x01
CAN_ERR_CRTL_TX_OVERFLOW = 0x02
CAN_ERR_CRTL_RX_WARNING = 0x04
CAN_ERR_CRTL_TX_WARNING = 0x08
CAN_ERR_CRTL_RX_PASSIVE = 0x10
CAN_ERR_CRTL_TX_PASSIVE = 0x20
CAN_ERR_CRTL_ACTIVE = 0x40

BUS_GONE_ERRNOS = frozenset({errno.ENETDOWN, errno.ENODEV, errno.ENXIO, errno.EBADF, errno.ENETUNREACH})
TX_FULL_ERRNOS = frozenset({errno.ENOBUFS, errno.EAGAIN})


@dataclass(frozen=True, slots=True)
class ErrorFrameInfo:
    """What one SocketCAN error frame says."""

    classes: int
    tx_timeout: bool
    lost_arbitration: bool
    controller: int
    """data[1] bits when CAN_ERR_CRTL is set (overflow, warning, passive, back to active)."""
    protocol: bool
    transceiver: bool
    no_ack: bool
    bus_off: bool
    bus_error: bool
    restarted: bool
    tx_error_count: int | None
    rx_error_count: int | None

    @property
    def error_passive(self) -> bool:
        return bool(self.controller & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE))

    @property
    def error_warning(self) -> bool:
        return bool(self.controller & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING))

    @property
    def back_to_active(self) -> bool:
        return bool(self.controller & CAN_ERR_CRTL_ACTIVE)

    @property
    def overflow(self) -> bool:
        return bool(self.controller & (CAN_ERR_CRTL_RX_OVERFLOW | CAN_ERR_CRTL_TX_OVERFLOW))

    def describe(self) -> str:
        parts = [
            name
            for name, on in (
                ("bus-off", self.bus_off),
                ("error-passive", self.error_passive),
                ("error-warning", self.error_warning),
                ("back-to-error-active", self.back_to_active),
                ("controller-overflow", self.overflow),
                ("lost-arbitration", self.lost_arbitration),
                ("no-ack", self.no_ack),
                ("tx-timeout", self.tx_timeout),
                ("protocol-violation", self.protocol),
                ("transceiver", self.transceiver),
                ("bus-error", self.bus_error),
                ("restarted", self.restarted),
            )
            if on
        ]
        return ", ".join(parts) or f"error class 0x{self.classes:03x}"


def decode_error_frame(msg: can.Message) -> ErrorFrameInfo:
    """Decode a SocketCAN error frame (``msg.is_error_frame``); missing data bytes read as 0."""
    cls = msg.arbitration_id & 0x1FFFFFFF
    data = bytes(msg.data) + bytes(8 - len(msg.data)) if len(msg.data) < 8 else bytes(msg.data)
    has_cnt = bool(cls & CAN_ERR_CNT)
    return ErrorFrameInfo(
        classes=cls,
        tx_timeout=bool(cls & CAN_ERR_TX_TIMEOUT),
        lost_arbitration=bool(cls & CAN_ERR_LOSTARB),
        controller=data[1] if cls & CAN_ERR_CRTL else 0,
        protocol=bool(cls & CAN_ERR_PROT),
        transceiver=bool(cls & CAN_ERR_TRX),
        no_ack=bool(cls & CAN_ERR_ACK),
        bus_off=bool(cls & CAN_ERR_BUSOFF),
        bus_error=bool(cls & CAN_ERR_BUSERROR),
        restarted=bool(cls & CAN_ERR_RESTARTED),
        tx_error_count=data[6] if has_cnt else None,
        rx_error_count=data[7] if has_cnt else None,
    )


def make_error_frame(classes: int, data: bytes = b"\x00" * 8, timestamp: float = 0.0) -> can.Message:
    """An error frame as SocketCAN delivers it (for tests and the simulated plant's fault injection)."""
    return can.Message(
        arbitration_id=classes,
        is_error_frame=True,
        is_extended_id=False,
        data=data,
        dlc=8,
        timestamp=timestamp,
    )


@dataclass(slots=True)
class BusHealth:
    """Counts and current flags of every bus-level fault. ``ok`` is what the loop's watchdog checks."""

    frames_rx: int = 0
    frames_tx: int = 0
    error_frames: int = 0
    bus_off: bool = False
    bus_off_events: int = 0
    error_passive: bool = False
    error_passive_events: int = 0
    error_warning: bool = False
    lost_arbitration: int = 0
    no_ack: int = 0
    tx_timeouts: int = 0
    controller_overflows: int = 0
    protocol_errors: int = 0
    transceiver_errors: int = 0
    restarts: int = 0
    tx_error_count: int = 0
    rx_error_count: int = 0
    tx_buffer_full: int = 0
    """Sends refused because the transmit queue was full (ENOBUFS): the frame was not sent."""
    tx_errors: int = 0
    rx_errors: int = 0
    bus_gone: bool = False
    """The interface went down or disappeared (ENETDOWN/ENODEV) or the bus was closed under us."""
    unknown_ids: int = 0
    """Frames with an ID (or ID type) the contract does not have, or remote frames."""
    last_unknown_id: int | None = None
    masquerade_frames: int = 0
    """Frames received on an ID rigctl itself sends (its commands, its heartbeat, the latch reset): rigctl
    never receives its own frames (``receive_own_messages`` off), so each is another sender — a rogue node
    or a second controller (one sender per ID). Any makes ``ok`` false."""
    masquerade_ids: tuple[int, ...] = ()
    """The IDs they came on, in order of first appearance."""
    last_error: str = ""
    last_errors: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not (self.bus_off or self.bus_gone or self.masquerade_frames)

    def on_masquerade(self, msg: can.Message, name: str) -> None:
        """A frame on one of rigctl's own TX IDs (``name``) from someone else."""
        self.masquerade_frames += 1
        fid = msg.arbitration_id
        if fid not in self.masquerade_ids:
            self.masquerade_ids = (*self.masquerade_ids, fid)
            self.note(f"masquerade: a frame on rigctl's own ID 0x{fid:03X} ({name}) from another sender")

    def note(self, text: str) -> None:
        """Remember an error description (the last 8), for the operator's view and the run log."""
        self.last_error = text
        self.last_errors.append(text)
        if len(self.last_errors) > 8:
            del self.last_errors[0]

    def on_error_frame(self, msg: can.Message) -> ErrorFrameInfo:
        info = decode_error_frame(msg)
        self.error_frames += 1
        if info.bus_off and not self.bus_off:
            self.bus_off_events += 1
        if info.bus_off:
            self.bus_off = True
        if info.restarted:
            self.restarts += 1
            self.bus_off = False
        if info.error_passive and not self.error_passive:
            self.error_passive_events += 1
        if info.error_passive:
            self.error_passive = True
        if info.error_warning:
            self.error_warning = True
        if info.back_to_active:
            self.error_passive = False
            self.error_warning = False
        self.lost_arbitration += info.lost_arbitration
        self.no_ack += info.no_ack
        self.tx_timeouts += info.tx_timeout
        self.controller_overflows += info.overflow
        self.protocol_errors += info.protocol
        self.transceiver_errors += info.transceiver
        if info.tx_error_count is not None:
            self.tx_error_count = info.tx_error_count
        if info.rx_error_count is not None:
            self.rx_error_count = info.rx_error_count
        self.note(f"error frame: {info.describe()}")
        return info

    def on_send_error(self, exc: can.CanError) -> None:
        code = getattr(exc, "error_code", None)
        if code in TX_FULL_ERRNOS or (code is None and "buffer full" in str(exc).lower()):
            self.tx_buffer_full += 1
            self.note(f"send: transmit queue full (ENOBUFS): {exc}")
        elif code in BUS_GONE_ERRNOS or _closed(exc):
            self.tx_errors += 1
            self.bus_gone = True
            self.note(f"send: bus gone: {exc}")
        else:
            self.tx_errors += 1
            self.note(f"send: {exc}")

    def on_recv_error(self, exc: BaseException) -> None:
        self.rx_errors += 1
        code = getattr(exc, "error_code", None) or getattr(exc, "errno", None)
        if code in BUS_GONE_ERRNOS or _closed(exc):
            self.bus_gone = True
            self.note(f"receive: bus gone: {exc}")
        else:
            self.note(f"receive: {exc}")

    def snapshot(self) -> BusHealth:
        """A copy for this cycle's readings (the live object keeps counting).

        Written out field by field, positionally: this runs every control cycle, and plain attribute reads
        (specialised by the interpreter) touch far less memory than a by-name copy (``getattr``/
        ``attrgetter`` look each name up on the type), which matters with the caches cold after the plant
        step. ``tests/can_bus/test_can_faults.py`` checks that every field is copied, in order. Where the
        class is a plain slots class (always, this module is never compiled) :func:`_fast_snapshot` replaces
        this method after the class: the same copy without the constructor's call."""
        return BusHealth(
            self.frames_rx,
            self.frames_tx,
            self.error_frames,
            self.bus_off,
            self.bus_off_events,
            self.error_passive,
            self.error_passive_events,
            self.error_warning,
            self.lost_arbitration,
            self.no_ack,
            self.tx_timeouts,
            self.controller_overflows,
            self.protocol_errors,
            self.transceiver_errors,
            self.restarts,
            self.tx_error_count,
            self.rx_error_count,
            self.tx_buffer_full,
            self.tx_errors,
            self.rx_errors,
            self.bus_gone,
            self.unknown_ids,
            self.last_unknown_id,
            self.masquerade_frames,
            self.masquerade_ids,
            self.last_error,
            list(self.last_errors),
        )

    def as_dict(self) -> dict[str, object]:
        d: dict[str, object] = {name: getattr(self, name) for name in self.__dataclass_fields__}
        d["last_errors"] = list(self.last_errors)
        d["ok"] = self.ok
        return d


def _fast_snapshot() -> Callable[[BusHealth], BusHealth] | None:
    """``BusHealth.snapshot`` generated from the fields: ``object.__new__`` and one slot store per field (the
    error list copied), not the dataclass's ``__init__`` — ~0.8k instructions a copy less (cachegrind, CPython
    3.11), every cycle. None where the class is not a plain slots class (its fields not member descriptors)."""
    names = [f.name for f in fields(BusHealth)]
    if not plain_slots(BusHealth):
        return None
    body = "".join(
        f"    s.{n} = list(self.{n})\n" if n == "last_errors" else f"    s.{n} = self.{n}\n" for n in names
    )
    src = f"def snapshot(self):\n    s = new(BusHealth)\n{body}    return s\n"
    env: dict[str, Any] = {"new": object.__new__, "BusHealth": BusHealth}
    exec(compile(src, "<rigctl.can.faults snapshot>", "exec"), env)
    return cast("Callable[[BusHealth], BusHealth]", env["snapshot"])


_SNAPSHOT = _fast_snapshot()
if _SNAPSHOT is not None:
    setattr(BusHealth, "snapshot", _SNAPSHOT)  # noqa: B010 (a method replaced: mypy refuses the assignment)


def _closed(exc: BaseException) -> bool:
    text = str(exc).lower()
    return "closed" in text or "shut down" in text or "no such device" in text or "network is down" in text
