"""Validation of every received frame against the contract: DLC, counter continuity, physical range, age.

cantools does not range-check on decode, so the limits of each signal (the DBC's ``[min|max]``) are checked
here; signals whose limits span their whole raw range (a 32-bit count) cannot be out of range and are skipped
so the per-frame cost stays about a microsecond (decode: :class:`~rigctl.can.codec.FrameDecoder`, cantools'
compiled layout without its dispatch). Nothing here raises on bad data: it is counted and the
frame is rejected, and the caller sees ``valid``/``stale`` flags.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar
import can
from cantools.database.can import Message

from rigctl.can.codec import FrameDecoder
from rigctl.can.dbc import COUNTER_MODULO, COUNTER_SIGNAL, cycle_time_s


@dataclass(slots=True)
class RxStats:
    """Counts of one received message since start."""

    frames: int = 0
    accepted: int = 0
    dlc_errors: int = 0
    counter_errors: int = 0
    """Frames whose counter was not previous + 1 (lost frames, a node reboot, or a repeated frame)."""
    repeated: int = 0
    """Frames with the same counter as the previous one: a frozen sender; rejected."""
    range_errors: int = 0
    decode_errors: int = 0
    stale_events: int = 0
    """Times the message went from fresh to stale."""
    last_rx_s: float = math.nan
    """Caller's clock at the last accepted frame."""
    last_error: str = ""

    @property
    def rejected(self) -> int:
        return self.dlc_errors + self.repeated + self.range_errors + self.decode_errors


def _ranged_signals(message: Message) -> tuple[tuple[str, float, float], ...]:
    """(name, min, max) of the signals whose DBC limits are narrower than what their bits can carry."""
    out = []
    for s in message.signals:
        if s.minimum is None and s.maximum is None:
            continue
        lo = -math.inf if s.minimum is None else float(s.minimum)
        hi = math.inf if s.maximum is None else float(s.maximum)
        if s.is_signed:
            raw_lo, raw_hi = -(1 << (s.length - 1)), (1 << (s.length - 1)) - 1
        else:
            raw_lo, raw_hi = 0, (1 << s.length) - 1
        phys = sorted((raw_lo * s.scale + s.offset, raw_hi * s.scale + s.offset))
        if lo <= phys[0] and hi >= phys[1]:
            continue
        out.append((s.name, lo, hi))
    return tuple(out)


class RxChannel:
    """Validation state of one received message (one per DBC message the drivers consume)."""

    __slots__ = (
        "_decode",
        "_has_counter",
        "_last_counter",
        "_ranged",
        "_stale_after_s",
        "_was_stale",
        "counter_jump",
        "cycle_s",
        "frame_id",
        "length",
        "message",
        "name",
        "stats",
    )

    stale_epoch: ClassVar[int] = 0
    """Bumped by every ``set_stale_floor``: whoever skips ``is_stale`` calls between frames (the heartbeat
    group of :class:`~rigctl.drivers.safety.Safety`) re-judges when it changes."""

    def __init__(self, message: Message, *, stale_factor: float = 2.5) -> None:
        self.message = message
        self.name = message.name
        self.frame_id = message.frame_id
        self.length = message.length
        self.cycle_s = cycle_time_s(message)
        self._stale_after_s = stale_factor * self.cycle_s
        self._ranged = _ranged_signals(message)
        self._decode = FrameDecoder(message).decode
        self._has_counter = any(s.name == COUNTER_SIGNAL for s in message.signals)
        self._last_counter = -1
        self._was_stale = True
        self.counter_jump = False
        """True when the last accepted frame's counter was not previous + 1 (cleared by the next good one)."""
        self.stats = RxStats()

    @property
    def stale_after_s(self) -> float:
        return self._stale_after_s

    def set_stale_floor(self, floor_s: float) -> None:
        """Never stale sooner than ``floor_s`` (wall-clock runs on a non-RT OS; see SafetyConfig)."""
        self._stale_after_s = max(self._stale_after_s, floor_s)
        RxChannel.stale_epoch += 1

    def accept(self, msg: can.Message, now_s: float) -> dict[str, float] | None:
        """Decoded physical values of ``msg`` if it passes every check, else None (and the reason counted)."""
        st = self.stats
        st.frames += 1
        data = msg.data
        if msg.dlc != self.length or len(data) != self.length:
            st.dlc_errors += 1
            st.last_error = f"DLC {msg.dlc}, expected {self.length}"
            return None
        try:
            values = self._decode(data)
        except Exception as exc:  # a corrupt frame must never raise into the loop
            st.decode_errors += 1
            st.last_error = f"decode: {exc}"
            return None
        for name, lo, hi in self._ranged:
            v = values[name]
            if not lo <= v <= hi:  # also catches NaN
                st.range_errors += 1
                st.last_error = f"{name}={v} outside [{lo}, {hi}]"
                return None
        if self._has_counter:
            c = int(values[COUNTER_SIGNAL])
            last = self._last_counter
            if last >= 0:
                if c == last:
                    st.repeated += 1
                    st.counter_errors += 1
                    st.last_error = f"counter {c} repeated"
                    return None
                if c != (last + 1) % COUNTER_MODULO:
                    st.counter_errors += 1
                    st.last_error = f"counter {c} after {last}"
                    self.counter_jump = True
                else:
                    self.counter_jump = False
            self._last_counter = c
        st.accepted += 1
        st.last_rx_s = now_s
        self._was_stale = False
        return values

    def is_stale(self, now_s: float) -> bool:
        """No accepted frame within ``stale_factor`` cycle times of ``now_s`` (or none ever). Counts events."""
        last = self.stats.last_rx_s
        stale = not (now_s - last <= self._stale_after_s)  # NaN (never received) is stale
        if stale and not self._was_stale:
            self.stats.stale_events += 1
        self._was_stale = stale
        return stale

    def reset_counter(self) -> None:
        """Forget the last counter (after a deliberate node restart)."""
        self._last_counter = -1
