"""What ``rigctl monitor`` shows: per message rate, last values, counter and validation errors, bus faults.

The monitor validates with the drivers' own rules (:class:`~rigctl.can.validate.RxChannel`) for every
message of the contract, including the ones rigctl sends (it watches the whole bus, another controller's
traffic included), and counts IDs the contract does not have.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import can
from cantools.database.can import Database

from rigctl.can.dbc import frame_bits_worst_case
from rigctl.can.faults import BusHealth
from rigctl.can.limits import DEFAULT_STALE_FACTOR
from rigctl.can.validate import RxChannel


@dataclass(slots=True)
class _Row:
    rx: RxChannel
    sender: str
    last: dict[str, Any] = field(default_factory=dict)
    first_s: float = math.nan
    last_s: float = math.nan
    tick_frames: int = 0
    rate_hz: float = 0.0


class BusMonitor:
    def __init__(
        self, db: Database, *, bitrate: int = 1_000_000, stale_factor: float = DEFAULT_STALE_FACTOR
    ) -> None:
        self.db = db
        self.bitrate = bitrate
        self.rows: dict[int, _Row] = {
            m.frame_id: _Row(RxChannel(m, stale_factor=stale_factor), ",".join(m.senders))
            for m in sorted(db.messages, key=lambda m: m.frame_id)
        }
        self.health = BusHealth()
        self.unknown: dict[int, int] = {}
        self.bits = 0
        self.start_s = math.nan
        self._tick_s = math.nan

    def feed(self, msg: can.Message, now_s: float) -> None:
        if self.start_s != self.start_s:
            self.start_s = self._tick_s = now_s
        self.health.frames_rx += 1
        if msg.is_error_frame:
            self.health.on_error_frame(msg)
            return
        self.bits += frame_bits_worst_case(msg.dlc, extended=msg.is_extended_id)
        row = None if msg.is_extended_id or msg.is_remote_frame else self.rows.get(msg.arbitration_id)
        if row is None:
            self.health.unknown_ids += 1
            self.health.last_unknown_id = msg.arbitration_id
            self.unknown[msg.arbitration_id] = self.unknown.get(msg.arbitration_id, 0) + 1
            return
        if row.first_s != row.first_s:
            row.first_s = now_s
        row.last_s = now_s
        values = row.rx.accept(msg, now_s)
        if values is not None:
            row.last = values

    def tick(self, now_s: float) -> None:
        """Update the per-message rates over the interval since the previous tick (live view)."""
        dt = now_s - self._tick_s
        if not dt > 0:
            return
        for row in self.rows.values():
            n = row.rx.stats.frames
            row.rate_hz = (n - row.tick_frames) / dt
            row.tick_frames = n
        self._tick_s = now_s

    def snapshot(self, now_s: float, *, live_rates: bool = False) -> dict[str, Any]:
        """JSON-ready view. Rates are frames over the whole monitoring time (or the last tick if live)."""
        duration = now_s - self.start_s if self.start_s == self.start_s else 0.0
        messages = {}
        for fid, row in self.rows.items():
            st = row.rx.stats
            if live_rates:
                rate = row.rate_hz
            else:
                rate = st.frames / duration if duration > 0 else 0.0
            messages[row.rx.name] = {
                "id": f"0x{fid:03X}",
                "sender": row.sender,
                "frames": st.frames,
                "rate_hz": rate,
                "expected_hz": 1.0 / row.rx.cycle_s,
                "counter_errors": st.counter_errors,
                "errors": st.rejected,
                "dlc_errors": st.dlc_errors,
                "range_errors": st.range_errors,
                "stale": st.frames > 0 and row.rx.is_stale(now_s),
                "age_s": now_s - row.last_s if row.last_s == row.last_s else None,
                "last_error": st.last_error,
                "last": {k: float(v) for k, v in row.last.items()},
            }
        return {
            "duration_s": duration,
            "frames": self.health.frames_rx,
            "bus_load": self.bits / duration / self.bitrate if duration > 0 else 0.0,
            "messages": messages,
            "unknown_ids": {f"0x{k:X}": v for k, v in sorted(self.unknown.items())},
            "bus": self.health.as_dict(),
        }
