"""The in-process bus of lockstep runs: python-can's ``virtual`` interface without its per-frame overheads.

python-can's :class:`~can.interfaces.virtual.VirtualBus` deep-copies every message for every receiver
(about 5 µs per frame here, once the largest single cost of the simulated plant). :class:`LeanVirtualBus`
is a ``VirtualBus`` subclass — same channels (it talks to stock ``VirtualBus`` instances), queues,
``preserve_timestamps``, filters, shutdown — that

* copies a frame by filling a new :class:`can.Message` with a fresh ``data`` bytearray (:func:`data_frame`),
  so each receiver still gets its own independent message;
* lets a sender that hands over a fresh frame (:meth:`LeanVirtualBus.send_owned`, the plant) skip the copy
  for the first receiver;
* answers ``recv(0)`` — the control loop's non-blocking drain — without BusABC's timing loop;
* with ``single_thread=True`` (lockstep: plant and loop take turns in one thread, nobody blocks in ``recv``)
  appends to the receivers' unbounded queues without taking their lock.

Together they double the plant's lockstep speed (``bench/bench_sim.py``).
"""

from __future__ import annotations

import itertools
import os
import queue
import time
from typing import Any

import can
from can.interfaces.virtual import VirtualBus

_channel_counter = itertools.count(1)

_FIELDS = frozenset(
    {
        "timestamp",
        "arbitration_id",
        "is_extended_id",
        "is_remote_frame",
        "is_error_frame",
        "channel",
        "dlc",
        "data",
        "is_fd",
        "is_rx",
        "bitrate_switch",
        "error_state_indicator",
    }
)
_FAST_NEW = frozenset(can.Message.__slots__) - {"__weakref__"} == _FIELDS
"""The fields of python-can 4.x's Message; if a future version adds one, :func:`data_frame` uses the
constructor instead of filling the slots itself."""
_new = can.Message.__new__


def _filled_frame(
    timestamp: float,
    arbitration_id: int,
    data: bytes | bytearray,
    dlc: int,
    is_extended_id: bool,
    channel: can.typechecking.Channel | None,
    is_rx: bool,
) -> can.Message:
    """A ``can.Message`` with its slots filled directly (the constructor's generality is most of its 0.6 µs)."""
    if not _FAST_NEW:
        return can.Message(
            timestamp=timestamp,
            arbitration_id=arbitration_id,
            is_extended_id=is_extended_id,
            channel=channel,
            dlc=dlc,
            data=data,
            is_rx=is_rx,
            check=False,
        )
    m = _new(can.Message)
    m.timestamp = timestamp
    m.arbitration_id = arbitration_id
    m.is_extended_id = is_extended_id
    m.is_remote_frame = False
    m.is_error_frame = False
    m.channel = channel
    m.dlc = dlc
    m.data = bytearray(data)
    m.is_fd = False
    m.is_rx = is_rx
    m.bitrate_switch = False
    m.error_state_indicator = False
    return m


def data_frame(
    timestamp: float,
    arbitration_id: int,
    data: bytes | bytearray,
    *,
    dlc: int,
    is_extended_id: bool = False,
    channel: can.typechecking.Channel | None = None,
    is_rx: bool = True,
) -> can.Message:
    """A classic CAN data frame, as ``can.Message(..., check=False)`` builds it, at a third of the cost
    (the plant builds ~3 per millisecond)."""
    return _filled_frame(timestamp, arbitration_id, data, dlc, is_extended_id, channel, is_rx)


def plain_data_frame(
    timestamp: float, arbitration_id: int, data: bytes, dlc: int, is_extended_id: bool
) -> can.Message:
    """:func:`data_frame` with its defaults (no channel, received), positional: the plant's per-frame call."""
    return _filled_frame(timestamp, arbitration_id, data, dlc, is_extended_id, None, True)


class LeanVirtualBus(VirtualBus):
    """A ``VirtualBus`` whose ``send`` copies messages shallowly and whose non-blocking receive skips the
    queue's condition variable (see the module docstring).

    ``single_thread=True`` (lockstep: the plant and rigctl take turns in one thread, nobody ever blocks in
    ``recv``) lets :meth:`send_owned` append to the receivers' queues without their lock and notify.
    """

    def __init__(self, *args: Any, single_thread: bool = False, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.single_thread = single_thread

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if timeout == 0.0:
            # Non-blocking poll, the common case in a control loop: the queue is unbounded (python-can's
            # default rx_queue_size=0), so popping its deque (atomic in CPython) needs no lock or notify.
            self._check_if_open()
            try:
                return self.queue.queue.popleft(), False
            except IndexError:
                return None, False
        return super()._recv_internal(timeout)

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """python-can's ``recv``; a zero timeout (the control loop's non-blocking drain) takes the short path
        of :meth:`recv_nowait` — same filters, same result, without BusABC's timing loop."""
        if timeout == 0.0:
            return self.recv_nowait()
        return super().recv(timeout)

    def recv_nowait(self) -> can.Message | None:
        """``recv(0)`` without BusABC's generic loop (timing, logging): the plant's per-frame drain."""
        self._check_if_open()
        q = self.queue.queue
        while q:
            try:
                msg = q.popleft()
            except IndexError:
                return None
            if self._filters is None or self._matches_filters(msg):
                return msg
        return None

    def drain_nowait(self) -> list[can.Message]:
        """Every frame received so far, oldest first, that passes the filters (what ``recv(0)`` repeated until
        None returns), in one call: the plant's command drain and the drivers' poll take all of it anyway.
        With ``single_thread`` the queue is taken whole; otherwise frame by frame (a sender may append
        meanwhile: what arrives during the drain is either in this list or left for the next)."""
        self._check_if_open()
        q = self.queue.queue
        if not q:
            return []
        if self.single_thread:
            frames = list(q)
            q.clear()
        else:
            frames = []
            pop = q.popleft
            try:
                while True:
                    frames.append(pop())
            except IndexError:
                pass
        if self._filters is not None:
            match = self._matches_filters
            frames = [m for m in frames if match(m)]
        return frames

    def send_owned(self, msg: can.Message) -> None:
        """Send a message the caller hands over and never touches again (the plant's fresh frames): the
        first receiver gets ``msg`` itself, every further receiver a copy, as :meth:`send` gives."""
        self._check_if_open()
        if not self.preserve_timestamps:
            msg.timestamp = time.time()
        first = True
        for bus_queue in self.channel:
            if bus_queue is self.queue and not self.receive_own_messages:
                continue
            if first:
                first = False
                msg.channel = self.channel_id
                msg.is_rx = bus_queue is not self.queue
                self._put(bus_queue, msg, None)
            else:
                self._put(bus_queue, self._copy(msg, bus_queue, msg.timestamp), None)

    def send_owned_many(self, msgs: list[can.Message]) -> None:
        """:meth:`send_owned` of each message, in order (a model frame's worth in one call). In lockstep
        (``single_thread``) with one receiver, the common case, the messages are appended to its queue at
        once; each receiver's queue ends up as repeated ``send_owned`` calls would leave it."""
        self._check_if_open()
        chan = self.channel
        if self.single_thread and len(chan) == 2 and not self.receive_own_messages:
            own = self.queue
            a, b = chan
            target = b if a is own else a if b is own else None
            if target is not None and target.maxsize == 0:
                channel_id = self.channel_id
                stamp = self.preserve_timestamps
                for msg in msgs:
                    if not stamp:
                        msg.timestamp = time.time()
                    msg.channel = channel_id
                    msg.is_rx = True  # the receiver is another bus
                target.queue.extend(msgs)
                return
        for msg in msgs:
            self.send_owned(msg)

    def _copy(self, msg: can.Message, bus_queue: queue.Queue[can.Message], timestamp: float) -> can.Message:
        if not (msg.is_remote_frame or msg.is_error_frame or msg.is_fd):
            return data_frame(
                timestamp,
                msg.arbitration_id,
                msg.data,
                dlc=msg.dlc,
                is_extended_id=msg.is_extended_id,
                channel=self.channel_id,
                is_rx=bus_queue is not self.queue,
            )
        return can.Message(
            timestamp=timestamp,
            arbitration_id=msg.arbitration_id,
            is_extended_id=msg.is_extended_id,
            is_remote_frame=msg.is_remote_frame,
            is_error_frame=msg.is_error_frame,
            channel=self.channel_id,
            dlc=msg.dlc,
            data=bytearray(msg.data),
            is_fd=msg.is_fd,
            is_rx=bus_queue is not self.queue,
            bitrate_switch=msg.bitrate_switch,
            error_state_indicator=msg.error_state_indicator,
            check=False,
        )

    def _put(self, bus_queue: queue.Queue[can.Message], msg: can.Message, timeout: float | None) -> bool:
        if self.single_thread and bus_queue.maxsize == 0:
            bus_queue.queue.append(msg)
            return True
        try:
            bus_queue.put(msg, block=True, timeout=timeout)
        except queue.Full:
            return False
        return True

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._check_if_open()
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        all_sent = True
        for bus_queue in self.channel:
            if bus_queue is self.queue and not self.receive_own_messages:
                continue
            if not self._put(bus_queue, self._copy(msg, bus_queue, timestamp), timeout):
                all_sent = False
        if not all_sent:
            raise can.CanOperationError("Could not send message to one or more recipients")


def unique_channel(prefix: str = "rigctl-sim") -> str:
    """A virtual channel name no other run in this process uses (so parallel runs never share a bus)."""
    return f"{prefix}-{os.getpid()}-{next(_channel_counter)}"


def open_virtual_pair(
    channel: str | None = None, *, single_thread: bool = False
) -> tuple[LeanVirtualBus, LeanVirtualBus]:
    """Two ends of one in-process bus with preserved timestamps: (plant side, rigctl side).
    ``single_thread``: both ends are driven from one thread (lockstep), see :class:`LeanVirtualBus`."""
    name = channel or unique_channel()
    plant_bus = LeanVirtualBus(channel=name, preserve_timestamps=True, single_thread=single_thread)
    rigctl_bus = LeanVirtualBus(channel=name, preserve_timestamps=True, single_thread=single_thread)
    return plant_bus, rigctl_bus
