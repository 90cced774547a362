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
from rigctl.can.dbc import COUNTER_MODULO, COUNTER_SIGNAL, cycle_time_s, start_delay_s
from rigctl.can.frame import filled_frame

_NO_LIMITS = (-math.inf, math.inf)
"""The limits of a signal the DBC gives none (one tuple, not one built per ``set``)."""

_PAYLOADS_KEPT = 1024
"""Encoded payloads a channel keeps (by its values): the commands repeat (a held set-point, the heartbeat's
state, the counter's 16 values), so most frames are a lookup, not an encode."""


class TxChannel:
    __slots__ = (
        "_cacheable",
        "_encode",
        "_limits",
        "_payloads",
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
        encoder = FrameEncoder(message)
        self._encode = encoder.encode
        self._cacheable = encoder.exact_by_value
        """Equal values give equal bytes (integer and linear non-float signals only): payloads kept by value."""
        self._payloads: dict[tuple[float, ...], bytes] = {}
        self._limits = {
            s.name: (float(s.minimum), float(s.maximum))
            for s in message.signals
            if s.minimum is not None and s.maximum is not None
        }
        self.values: dict[str, float] = {s.name: 0 for s in message.signals}
        self.counter = 0
        delay_s = start_delay_s(message)
        self.next_due_s = delay_s - self.cycle_s if delay_s > 0.0 else -math.inf
        """The first frame at the first call; the next at the message's start delay on the run's clock
        (``GenMsgStartDelayTime``: its phase, as if one had gone out a cycle before it) or one cycle after the
        first; then one a cycle, the phase kept while each goes out in time."""
        self.sent_frames = 0

    def due(self, now_s: float) -> bool:
        return now_s >= self.next_due_s - self._tol_s

    def set(self, name: str, value: float) -> None:
        lo, hi = self._limits.get(name, _NO_LIMITS)
        if value != value:  # NaN: the signal's minimum (0 for every command of the contract)
            value = lo if math.isfinite(lo) else 0.0
        self.values[name] = lo if value < lo else hi if value > hi else value

    def build(self, now_s: float) -> can.Message:
        values = self.values
        values[COUNTER_SIGNAL] = self.counter
        if self._cacheable:
            key = tuple(values.values())  # the signals' order is fixed (``values`` is built once)
            data = self._payloads.get(key)
            if data is None:
                data = self._encode(values)  # an error is raised, never kept
                payloads = self._payloads
                if len(payloads) >= _PAYLOADS_KEPT:
                    payloads.clear()
                payloads[key] = data
        else:
            data = self._encode(values)
        # can.Message(now_s, frame_id, is_extended_id=False, channel=None, dlc=len(data), data, is_rx=False,
        # check=False), its slots filled directly (test_can_codec checks every field of the result)
        return filled_frame(now_s, self.frame_id, data, len(data), False, None, False)

    def mark_sent(self, now_s: float) -> None:
        self.counter = (self.counter + 1) % COUNTER_MODULO
        self.sent_frames += 1
        nxt = self.next_due_s + self.cycle_s
        self.next_due_s = nxt if nxt > now_s else now_s + self.cycle_s
