"""The in-process bus of lockstep runs: python-can's ``virtual`` interface, minus a deep copy per frame.

python-can's :class:`~can.interfaces.virtual.VirtualBus` deep-copies every message for every receiver
(about 5 µs per frame here, the largest single cost of the simulated plant at ~8 frames per millisecond). A
:class:`can.Message` holds only scalars and its ``data`` bytearray, so a shallow copy with a fresh
``bytearray`` gives each receiver its own independent message at a fifth of the cost. Everything else —
channels shared with plain ``VirtualBus`` instances, queues, ``preserve_timestamps``, shutdown — is
python-can's own code: :class:`LeanVirtualBus` is a ``VirtualBus`` and can talk to one.
"""

from __future__ import annotations

import copy
import itertools
import os
import queue
import time

import can
from can.interfaces.virtual import VirtualBus

_channel_counter = itertools.count(1)


class LeanVirtualBus(VirtualBus):
    """A ``VirtualBus`` whose ``send`` copies messages shallowly (see the module docstring)."""

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._check_if_open()
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        all_sent = True
        for bus_queue in self.channel:
            if bus_queue is self.queue and not self.receive_own_messages:
                continue
            msg_copy = copy.copy(msg)
            msg_copy.data = bytearray(msg.data)
            msg_copy.timestamp = timestamp
            msg_copy.channel = self.channel_id
            msg_copy.is_rx = bus_queue is not self.queue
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
