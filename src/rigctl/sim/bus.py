"""The in-process bus of simulated runs: a python-can bus built on :class:`can.BusABC`'s public interface alone.

python-can's :class:`~can.interfaces.virtual.VirtualBus` deep-copies every message for every receiver (about
5 µs per frame here, once the largest single cost of the simulated plant), and going faster by subclassing it
meant relying on its internals (its queues, its channel table, its private checks). :class:`LeanVirtualBus`
is its own ``BusABC``: it implements what python-can asks an interface to implement — ``send``,
``_recv_internal``, ``_apply_filters``, ``shutdown`` — and nothing else of python-can's is touched, so any
caller uses it as it uses any bus (``recv``, ``send``, ``set_filters``, ``filters``, ``shutdown``). Buses
opened with the same channel name in one process share one bus; a frame sent on one is received by every
other (and by the sender only with ``receive_own_messages``). Each receiver gets its own copy
(a new :class:`can.Message` with a fresh ``data`` bytearray, its slots filled directly); timestamps are the sender's
with ``preserve_timestamps`` (lockstep), else ``time.time()``.

Cheap where it matters: a receiver's queue is a plain ``deque`` (appends and pops are atomic in CPython; a
lock and condition are taken only when a receiver blocks in ``recv`` with a timeout), ``recv(0)`` — the
control loop's non-blocking drain — pops it directly. The simulated plant (which knows its bus) uses two
more methods: :meth:`LeanVirtualBus.send_owned_many` (a frame's messages handed over without a copy for the
first receiver) and :meth:`LeanVirtualBus.drain_nowait` (every pending command in one call).
"""

from __future__ import annotations

import itertools
import os
import threading
import time
from collections import deque
from typing import Any

import can

from rigctl.can.frame import FAST_NEW as _FAST_NEW  # the sim nodes' too (``sim/nodes/base.py``)
from rigctl.can.frame import filled_frame as _filled_frame

_channel_counter = itertools.count(1)
_new = can.Message.__new__
"""``can.Message.__new__`` (``LeanVirtualBus.send`` inlines :func:`~rigctl.can.frame.filled_frame`: the hottest
loop of a received command; ``tests/sim/test_sim_bus.py`` holds it equal to the constructor's message)."""


def plain_data_frame(
    timestamp: float, arbitration_id: int, data: bytes, dlc: int, is_extended_id: bool
) -> can.Message:
    """A classic CAN data frame (no channel, received), as ``can.Message(..., check=False)`` builds it, at a
    third of the cost: the plant's per-frame call (it builds ~3 per millisecond)."""
    return _filled_frame(timestamp, arbitration_id, data, dlc, is_extended_id, None, True)


def _copy(msg: can.Message, channel: str, timestamp: float) -> can.Message:
    """The receiver's own copy of ``msg`` (as python-can's virtual bus gives one, without its deep copy)."""
    if not (msg.is_remote_frame or msg.is_error_frame or msg.is_fd):
        return _filled_frame(
            timestamp, msg.arbitration_id, msg.data, msg.dlc, msg.is_extended_id, channel, True
        )
    return can.Message(
        timestamp=timestamp,
        arbitration_id=msg.arbitration_id,
        is_extended_id=msg.is_extended_id,
        is_remote_frame=msg.is_remote_frame,
        is_error_frame=msg.is_error_frame,
        channel=channel,
        dlc=msg.dlc,
        data=bytearray(msg.data),
        is_fd=msg.is_fd,
        is_rx=True,
        bitrate_switch=msg.bitrate_switch,
        error_state_indicator=msg.error_state_indicator,
        check=False,
    )


_Filter = tuple[int, int, bool | None]


def _compile_filters(filters: can.typechecking.CanFilters | None) -> tuple[_Filter, ...] | None:
    """``set_filters``' dicts as (id & mask, mask, extended or None); None for no filtering."""
    if not filters:
        return None
    out = []
    for f in filters:
        mask = int(f["can_mask"])
        ext = f.get("extended")
        out.append((int(f["can_id"]) & mask, mask, None if ext is None else bool(ext)))
    return tuple(out)


def _passes(filters: tuple[_Filter, ...], msg: can.Message) -> bool:
    """python-can's filter rule (``BusABC.set_filters``): any filter with ``id & mask == can_id & mask`` and,
    where it says ``extended``, the same ID type."""
    fid = msg.arbitration_id
    for want, mask, ext in filters:
        if fid & mask == want and (ext is None or ext == msg.is_extended_id):
            return True
    return False


_channels: dict[str, list[LeanVirtualBus]] = {}
_channels_lock = threading.Lock()


class LeanVirtualBus(can.BusABC):
    """One end of an in-process bus (see the module docstring).

    ``single_thread=True`` (lockstep: the plant and rigctl take turns in one thread, nobody ever blocks in
    ``recv``) lets :meth:`drain_nowait` take a queue whole instead of frame by frame.
    """

    def __init__(
        self,
        channel: str = "channel-0",
        *,
        receive_own_messages: bool = False,
        preserve_timestamps: bool = False,
        single_thread: bool = False,
        can_filters: can.typechecking.CanFilters | None = None,
        **kwargs: Any,
    ) -> None:
        self.channel_id = str(channel)
        self.channel_info = f"rigctl lean virtual bus, channel {self.channel_id}"
        self.receive_own_messages = receive_own_messages
        self.preserve_timestamps = preserve_timestamps
        self.single_thread = single_thread
        self._rx: deque[can.Message] = deque()
        self._cond = threading.Condition()
        self._waiting = 0
        self._compiled: tuple[_Filter, ...] | None = None
        self._closed = False
        self._plain = True
        """Open and without filters: ``recv(0)`` may pop the queue as it is."""
        with _channels_lock:
            self._peers = _channels.setdefault(self.channel_id, [])
            self._peers.append(self)
        super().__init__(channel=self.channel_id, can_filters=can_filters, **kwargs)

    # ---- python-can's interface hooks ----------------------------------------------------------------------
    def _apply_filters(self, filters: can.typechecking.CanFilters | None) -> None:
        # Filtered here, not by BusABC: _recv_internal reports its frames as already filtered.
        self._compiled = _compile_filters(filters)
        self._plain = self._compiled is None and not self._closed

    def _check_open(self) -> None:
        if self._closed:
            raise can.CanOperationError("Cannot operate on a closed bus")

    def _deliver(self, rx: LeanVirtualBus, msg: can.Message) -> None:
        rx._rx.append(msg)
        if rx._waiting:  # someone blocks in recv(timeout): wake it (see _recv_internal for why this is safe)
            with rx._cond:
                rx._cond.notify_all()

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Every other bus on the channel (and this one with ``receive_own_messages``) gets its own copy."""
        if self._closed:
            self._check_open()
        stamp = msg.timestamp if self.preserve_timestamps else time.time()
        plain = _FAST_NEW and not (msg.is_remote_frame or msg.is_error_frame or msg.is_fd)
        for rx in self._peers:
            if rx is self and not self.receive_own_messages:
                continue
            if plain:  # _filled_frame, inlined: rigctl's commands, every cycle
                copy = _new(can.Message)
                copy.timestamp = stamp
                copy.arbitration_id = msg.arbitration_id
                copy.is_extended_id = msg.is_extended_id
                copy.is_remote_frame = False
                copy.is_error_frame = False
                copy.channel = self.channel_id
                copy.dlc = msg.dlc
                copy.data = bytearray(msg.data)
                copy.is_fd = False
                copy.is_rx = rx is not self
                copy.bitrate_switch = False
                copy.error_state_indicator = False
            else:
                copy = _copy(msg, self.channel_id, stamp)
                copy.is_rx = rx is not self
            rx._rx.append(copy)
            if rx._waiting:  # _deliver's wake-up
                with rx._cond:
                    rx._cond.notify_all()

    def _pop(self) -> can.Message | None:
        """The oldest pending frame that passes the filters, or None (never blocks)."""
        q = self._rx
        flt = self._compiled
        while q:
            try:
                msg = q.popleft()
            except IndexError:  # another thread took the last one
                return None
            if flt is None or _passes(flt, msg):
                return msg
        return None

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        self._check_open()
        msg = self._pop()
        if msg is not None or timeout == 0.0:
            return msg, True
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            # _waiting is raised before the queue is looked at again, under the lock: a sender that appended
            # before seeing it is seen here; one that sees it notifies once this thread waits.
            self._waiting += 1
            try:
                while True:
                    msg = self._pop()
                    if msg is not None:
                        return msg, True
                    self._check_open()
                    remaining = None if deadline is None else deadline - time.monotonic()
                    if remaining is not None and remaining <= 0.0:
                        return None, True
                    self._cond.wait(remaining)
            finally:
                self._waiting -= 1

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """python-can's ``recv``; a zero timeout (the control loop's non-blocking drain) pops the queue
        directly — the same frames, filters applied, without BusABC's timing loop."""
        if timeout == 0.0:
            if self._plain:  # open, no filters
                q = self._rx
                return q.popleft() if q else None  # one consumer per bus: non-empty stays non-empty
            self._check_open()
            return self._pop()
        return super().recv(timeout)

    def shutdown(self) -> None:
        if not self._closed:
            self._closed = True
            self._plain = False
            with _channels_lock:
                if self in self._peers:
                    self._peers.remove(self)
                if not self._peers and _channels.get(self.channel_id) is self._peers:
                    del _channels[self.channel_id]
            with self._cond:
                self._cond.notify_all()
        super().shutdown()

    # ---- the simulated plant's own calls ---------------------------------------------------------------------
    def drain_nowait(self) -> list[can.Message]:
        """Every frame received so far, oldest first, that passes the filters (what ``recv(0)`` repeated until
        None returns), in one call. With ``single_thread`` the queue is taken whole; otherwise frame by frame
        (a sender may append meanwhile: what arrives during the drain is in this list or left for the next)."""
        if self._closed:  # _check_open's test first: a call less per frame
            self._check_open()
        q = self._rx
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
        flt = self._compiled
        if flt is not None:
            frames = [m for m in frames if _passes(flt, m)]
        return frames

    def send_owned_many(self, msgs: list[can.Message]) -> None:
        """Send messages the caller hands over and never touches again (the plant's fresh frames), in order:
        the first receiver gets the messages themselves, every further receiver its copies, as :meth:`send`
        gives. Each receiver's queue ends up as a :meth:`send` per message would leave it."""
        if self._closed:  # _check_open's test first: a call less per frame
            self._check_open()
        first = True
        stamp_now = not self.preserve_timestamps
        channel = self.channel_id
        for rx in self._peers:
            if rx is self and not self.receive_own_messages:
                continue
            if first:
                first = False
                for msg in msgs:
                    if stamp_now:
                        msg.timestamp = time.time()
                    msg.channel = channel
                    msg.is_rx = rx is not self
                if rx._waiting:
                    for msg in msgs:
                        self._deliver(rx, msg)
                else:
                    rx._rx.extend(msgs)
            else:
                for msg in msgs:
                    copy = _copy(msg, channel, msg.timestamp)
                    copy.is_rx = rx is not self
                    self._deliver(rx, copy)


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
