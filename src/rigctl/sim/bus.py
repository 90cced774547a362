"""The in-process bus of lockstep runs: python-can's ``virtual`` interface, minus a deep copy per frame.

python-can's :class:`~can.interfaces.virtual.VirtualBus` deep-copies every message for every receiver
(about 5 µs per frame here, the largest single cost of the simulated plant). A :class:`can.Message` holds
only scalars and its ``data`` bytearray, so constructing a new one (``check=False``: the sender's message is
already valid) with a fresh ``data`` bytearray gives each receiver its own
independent message at a tenth of the cost. Everything else —
channels shared with plain ``VirtualBus`` instances, queues, ``preserve_timestamps``, shutdown — is
python-can's own code: :class:`LeanVirtualBus` is a ``VirtualBus`` and can talk to one.
"""

from __future__ import annotations

import itertools
import os
import queue
import time

import can
from can.interfaces.virtual import VirtualBus

_channel_counter = itertools.count(1)


class LeanVirtualBus(VirtualBus):
    """A ``VirtualBus`` whose ``send`` copies messages shallowly and whose non-blocking receive skips the
    queue's condition variable (see the module docstring)."""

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

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._check_if_open()
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        all_sent = True
        for bus_queue in self.channel:
            if bus_queue is self.queue and not self.receive_own_messages:
                continue
            msg_copy = can.Message(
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
            try:
                bus_queue.put(msg_copy, block=True, timeout=timeout)
            except queue.Full:
                all_sent = False
        if not all_sent:
            raise can.CanOperationError("Could not send message to one or more recipients")


def unique_channel(prefix: str = "rigctl-sim") -> str:
    """A virtual channel name no other run in this process uses (so parallel runs never share a bus)."""
    return f"{prefix}-{os.getpid()}-{next(_channel_counter)}"


def open_virtual_pair(channel: str | None = None) -> tuple[LeanVirtualBus, LeanVirtualBus]:
    """Two ends of one in-process bus with preserved timestamps: (plant side, rigctl side)."""
    name = channel or unique_channel()
    plant_bus = LeanVirtualBus(channel=name, preserve_timestamps=True)
    rigctl_bus = LeanVirtualBus(channel=name, preserve_timestamps=True)
    return plant_bus, rigctl_bus
