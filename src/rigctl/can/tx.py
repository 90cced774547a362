"""Transmit side of one contract message: its values, rolling counter and cycle schedule.

Values are clamped to the DBC's physical limits before encoding (the drivers clamp to the rig's limits
first; this is the last line, so an encode can never raise in the loop). A due frame that cannot be sent
keeps its due time and is retried on the next call, one frame per call: never a burst.
"""

from __future__ import annotations

import math

import can
from cantools.database.can import Message

from rigctl.can.codec import FrameEncoder
from rigctl.can.dbc import COUNTER_MODULO, COUNTER_SIGNAL, cycle_time_s


class TxChannel:
    __slots__ = (
        "_encode",
        "_limits",
        "_tol_s",
        "counter",
        "cycle_s",
        "frame_id",
        "message",
        "name",
        "next_due_s",
        "sent_frames",
        "values",
    )

    def __init__(self, message: Message) -> None:
        self.message = message
        self.name = message.name
        self.frame_id = message.frame_id
        self.cycle_s = cycle_time_s(message)
        self._tol_s = 0.01 * self.cycle_s
        self._encode = FrameEncoder(message).encode
        self._limits = {
            s.name: (float(s.minimum), float(s.maximum))
            for s in message.signals
            if s.minimum is not None and s.maximum is not None
        }
        self.values: dict[str, float] = {s.name: 0 for s in message.signals}
        self.counter = 0
        self.next_due_s = -math.inf
        self.sent_frames = 0

    def due(self, now_s: float) -> bool:
        return now_s >= self.next_due_s - self._tol_s

    def set(self, name: str, value: float) -> None:
        lo, hi = self._limits.get(name, (-math.inf, math.inf))
        if value != value:  # NaN: the signal's minimum (0 for every command of the contract)
            value = lo if math.isfinite(lo) else 0.0
        self.values[name] = lo if value < lo else hi if value > hi else value

    def build(self, now_s: float) -> can.Message:
        self.values[COUNTER_SIGNAL] = self.counter
        data = self._encode(self.values)
        # can.Message(timestamp, arbitration_id, is_extended_id, is_remote_frame, is_error_frame, channel, dlc,
        # data, is_fd, is_rx): positionally, 0.25 µs cheaper per frame than by keyword (test_can_codec
        # checks every field of the result, so a reordered signature in a future python-can fails loudly)
        return can.Message(now_s, self.frame_id, False, False, False, None, len(data), data, False, False)

    def mark_sent(self, now_s: float) -> None:
        self.counter = (self.counter + 1) % COUNTER_MODULO
        self.sent_frames += 1
        nxt = self.next_due_s + self.cycle_s
        self.next_due_s = nxt if nxt > now_s else now_s + self.cycle_s
