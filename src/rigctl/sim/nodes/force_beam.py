"""Strain-gauge brake-force beam and its 24-bit amplifier: raw ADC counts, as the real amplifier reports them.

The beam sees the true pad–disk friction force; the amplifier adds its zero offset, span error, a first-order
low-pass and white noise, then converts to counts with the calibration the drivers use
(``force_n = (RawCounts − offset_counts) · span_n_per_count``, configs/calibration.yaml). With the realism
offset at 0 and span error at 0, rigctl's calibrated reading equals the filtered true force plus noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from rigctl.sim.nodes.base import NodeContext, Signals, SimNode, TxSchedule

_ADC_MIN, _ADC_MAX = -(1 << 23), (1 << 23) - 1


@dataclass(frozen=True)
class AmplifierCalibration:
    """What the calibration file says about the amplifier (the sim's amplifier is built to match it)."""

    offset_counts: float = 0.0
    span_n_per_count: float = 0.001
    rated_load_n: float = 2000.0
    """Above it the amplifier sets ``Overload``."""


class ForceBeamNode(SimNode):
    dbc_name = "FORCE_BEAM"
    target = "force_beam"
    self_limited = frozenset({"State", "Errors", "RawCounts"})

    def __init__(self, ctx: NodeContext, calibration: AmplifierCalibration | None = None) -> None:
        super().__init__(ctx)
        self.cal = calibration or AmplifierCalibration()
        self.amplitude_scale = 1.0 / self.cal.span_n_per_count
        real = ctx.sim.force_beam
        self.noise_n = real.noise_n
        self.offset_n = real.offset_n
        self.gain = 1.0 + real.span_error
        self.reference_load_n = 0.0
        """A known load hung on the beam (``rigctl calibrate force`` on the simulated plant), added to the brake force."""
        self.bandwidth_hz = real.bandwidth_hz
        self.rated_load_n = self.cal.rated_load_n
        self.filtered_n = 0.0
        self._last_t_s: float | None = None
        self._alphas: dict[float, float] = {}
        self._alpha_bw = self.bandwidth_hz

    def main_signal(self, message_name: str) -> str | None:
        return "RawCounts" if message_name == "FORCE_BEAM" else None

    def default_amplitude(self, kind: str) -> float:
        return 200.0 if kind == "noise_burst" else 2000.0

    def on_reboot(self, t_s: float) -> None:
        self.filtered_n = 0.0
        self._last_t_s = None

    def signals(self, tx: TxSchedule, t_s: float, truth: Any) -> Signals:
        return self.final_signals(tx, t_s, truth, False)

    def final_signals(self, tx: TxSchedule, t_s: float, truth: Any, final: bool = True) -> Signals:
        """``signals`` then ``postprocess`` (whole ADC counts, saturated and flagged); ``final=False``: ``signals``."""
        force_n = float(truth.brake_force_n) + self.reference_load_n
        if self.bandwidth_hz > 0.0 and self._last_t_s is not None:
            dt = t_s - self._last_t_s
            if self.bandwidth_hz != self._alpha_bw:
                self._alpha_bw = self.bandwidth_hz
                self._alphas.clear()
            alpha = self._alphas.get(dt)
            if alpha is None:  # dt takes a dozen float values (k·frame_s − (k−1)·frame_s): computed once each
                alpha = 1.0 - math.exp(-2.0 * math.pi * self.bandwidth_hz * dt)
                if len(self._alphas) < 256:
                    self._alphas[dt] = alpha
            self.filtered_n += alpha * (force_n - self.filtered_n)
        else:
            self.filtered_n = force_n
        self._last_t_s = t_s
        measured_n = self.gain * self.filtered_n + self.offset_n
        if self.noise_n > 0.0:
            measured_n += self.gauss(self.noise_n)
        # float | int: whole counts once final (round); mypyc keeps a variable declared float a C double
        raw: float | int = self.cal.offset_counts + measured_n / self.cal.span_n_per_count
        saturated = 0
        if final:
            raw = round(raw)
            if raw <= _ADC_MIN or raw >= _ADC_MAX:
                saturated = 1
                raw = max(_ADC_MIN, min(_ADC_MAX, raw))
        return {
            "RawCounts": raw,
            "Overload": 1 if abs(force_n) > self.rated_load_n else 0,
            "AmpFault": 0,
            "AdcSaturated": saturated,
        }

    def postprocess(self, tx: TxSchedule, values: Signals) -> None:
        raw = values.get("RawCounts")
        if raw is None:
            return
        counts = round(raw)
        if counts <= _ADC_MIN or counts >= _ADC_MAX:
            values["AdcSaturated"] = 1
            counts = max(_ADC_MIN, min(_ADC_MAX, counts))
        values["RawCounts"] = counts
