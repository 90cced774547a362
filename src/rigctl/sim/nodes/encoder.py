"""Wheelset and roller incremental encoder nodes: whole counts latched on the node's own µs clock.

The count is the true shaft angle in counts (``EncCountsPerRev`` from the DBC) plus the interpolator's
position noise, truncated to whole counts, wrapped modulo 2^32; the timestamp is the node's clock at the
latch, wrapped modulo 2^24 µs. rigctl gets speed as Δcount/Δtimestamp, immune to bus jitter, as on the rig.
A reboot restarts the count from zero (an incremental encoder has no absolute position).
"""

from __future__ import annotations

import math
import operator
from typing import Any

from rigctl.can.dbc import counts_per_rev
from rigctl.sim.nodes.base import NodeContext, Signals, SimNode, TxSchedule

_COUNT_MOD = 1 << 32
_TS_MOD = 1 << 24
_OVERSPEED_COUNTS_PER_S = 8.0e6
"""Input frequency limit of the interpolator (counts/s): 8e6 counts/s is ~770 rad/s at 65536 counts/rev,
above the rig's 400 km/h design limit on both shafts."""


class EncoderNode(SimNode):
    """Shared code of the two encoders; subclasses say which shaft they read."""

    message_name = ""
    self_limited = frozenset({"State", "Errors", "Count", "TimestampUs"})

    def __init__(self, ctx: NodeContext) -> None:
        super().__init__(ctx)
        self.counts_per_rev = counts_per_rev(ctx.dbc, self.message_name)
        self.counts_per_rad = self.counts_per_rev / (2.0 * math.pi)
        self._shaft = operator.attrgetter(*self.shaft_fields)
        self.count_origin = 0.0
        """Counts subtracted from the shaft's absolute count (set at a reboot: the count restarts at 0)."""
        self.clock_origin_s = self.rng.uniform(0.0, _TS_MOD * 1e-6) if ctx.sim.encoder.clock_offset else 0.0
        self.noise_counts = ctx.sim.encoder.interpolation_noise_counts
        self.last_count = 0
        self.direction = 0
        self._rezero_pending = False

    shaft_fields: tuple[str, str] = ("", "")
    """The truth's (angle, angular speed) fields of this encoder's shaft."""

    def shaft(self, truth: Any) -> tuple[float, float]:
        """(angle_rad, omega_radps) of this encoder's shaft."""
        angle, omega = self._shaft(truth)
        return float(angle), float(omega)

    def main_signal(self, message_name: str) -> str | None:
        return "Count" if message_name == self.message_name else None

    def default_amplitude(self, kind: str) -> float:
        return 50.0 if kind == "noise_burst" else 1000.0

    def on_reboot(self, t_s: float) -> None:
        # The count restarts at 0 where the shaft is when the node comes back (the first frame after boot).
        self._rezero_pending = True
        self.clock_origin_s = -t_s
        self.last_count = 0

    def _timestamp_us(self, t_s: float) -> int:
        return round((t_s + self.clock_origin_s) * 1e6) % _TS_MOD

    def signals(self, tx: TxSchedule, t_s: float, truth: Any) -> Signals:
        return self.final_signals(tx, t_s, truth, False)

    def final_signals(self, tx: TxSchedule, t_s: float, truth: Any, final: bool = True) -> Signals:
        """``signals`` then ``postprocess`` (which on a whole count is the wrap); ``final=False``: ``signals``."""
        angle_rad, omega_radps = self._shaft(truth)  # shaft() without its float() copies (same arithmetic)
        if self._rezero_pending:
            self.count_origin = angle_rad * self.counts_per_rad
            self._rezero_pending = False
        counts = angle_rad * self.counts_per_rad - self.count_origin
        if self.noise_counts > 0.0:
            counts += self.gauss(self.noise_counts)
        count = math.floor(counts)
        if count != self.last_count:
            self.direction = 0 if count > self.last_count else 1
            self.last_count = count
        return {
            "Count": count % _COUNT_MOD if final else count,
            "TimestampUs": round((t_s + self.clock_origin_s) * 1e6) % _TS_MOD,  # _timestamp_us, inlined
            "Direction": self.direction,
            "SignalFault": 0,
            "CountError": 0,
            "Overspeed": 1 if abs(omega_radps) * self.counts_per_rad > _OVERSPEED_COUNTS_PER_S else 0,
        }

    def postprocess(self, tx: TxSchedule, values: Signals) -> None:
        if "Count" in values:
            values["Count"] = math.floor(values["Count"]) % _COUNT_MOD

    def refresh_frozen(self, tx: TxSchedule, values: Signals, t_s: float, truth: Any) -> None:
        # A stuck count with a running latch clock: the node reports "no motion", as a seized sensor would.
        values["TimestampUs"] = self._timestamp_us(t_s)


class WheelEncoderNode(EncoderNode):
    dbc_name = "WHEEL_ENC"
    target = "wheel_encoder"
    message_name = "WHEEL_ENC"
    shaft_fields = ("wheel_angle_rad", "wheel_omega_radps")


class RollerEncoderNode(EncoderNode):
    dbc_name = "ROLLER_ENC"
    target = "roller_encoder"
    message_name = "ROLLER_ENC"
    shaft_fields = ("roller_angle_rad", "roller_omega_radps")
