"""Strain-gauge brake-force beam (``FORCE_BEAM``): raw ADC counts → newtons, with calibration and tare.

``force_n = (raw - offset_counts) * span_n_per_count - tare_n``. The calibration (offset, span) is the
amplifier's, from the calibration file; the tare is the run's, taken at zero pressure before braking
(``begin_tare`` … ``end_tare``), because the beam's zero drifts with temperature between calibrations.
A cycle without a new frame (and no new tare or calibration) returns the previous reading object with only its
staleness re-judged, so treat readings as read-only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import itemgetter
from typing import Any

import can
from cantools.database.can import Database

from rigctl.base.slots import plain_slots
from rigctl.can.calibration import ForceBeamCalibration
from rigctl.can.dbc import FORCE_BEAM
from rigctl.can.limits import DEFAULT_STALE_FACTOR
from rigctl.can.validate import RxChannel
from rigctl.drivers.device import SingleMessageDevice

_NO_FLAGS = (False, False, False)
"""``ForceBeam._flags`` with no status bit set (tests/drivers/test_devices.py)."""


@dataclass(slots=True)
class ForceReading:
    t_s: float
    force_n: float
    """Calibrated and tared brake force (NaN before the first frame)."""
    raw_counts: int
    tare_n: float
    valid: bool
    """Fresh, accepted, no status bit, and within ±1.5 × the beam's rated load."""
    stale: bool
    overload: bool
    amp_fault: bool
    adc_saturated: bool
    implausible: bool
    counter_error: bool
    counter_fault: bool
    """``RxChannel.counter_fault`` (counters enforced): the reading is not ``valid`` while it holds."""
    frames: int
    errors: int
    counter_errors: int


_FAST_READING = plain_slots(ForceReading)
"""``ForceReading`` is a plain slots class (pure Python; a compiled build's is native): ``ForceBeam.reading``
builds it by ``object.__new__`` and a slot store per field, not the dataclass's ``__init__`` (~1k instructions
less, every cycle). ``tests/drivers/test_fast_readings.py`` holds the two builds equal."""
_new: Any = object.__new__


class ForceBeam(SingleMessageDevice):
    def __init__(
        self,
        db: Database,
        calibration: ForceBeamCalibration | None = None,
        *,
        stale_factor: float = DEFAULT_STALE_FACTOR,
    ) -> None:
        self.rx = RxChannel(db.get_message_by_name(FORCE_BEAM), stale_factor=stale_factor)
        self._pick = itemgetter(*self.rx.indices("RawCounts", "Overload", "AmpFault", "AdcSaturated"))
        self.set_calibration(calibration or ForceBeamCalibration())
        self.tare_n = 0.0
        self._cached_key: tuple[int, float] = (-1, 0.0)
        self._raw = 0
        self._force_untared_n = math.nan
        self._flags = (False, False, False)
        self._tare_sum = 0.0
        self._tare_n_samples = 0
        self._tare_diff_sq = 0.0
        self._tare_diffs = 0
        self._tare_prev_raw: int | None = None
        self._taring = False
        self.tare_diff_rms_counts = math.nan
        """RMS of the frame-to-frame change of the raw counts during the last tare (the amplifier's own noise
        at rest, in ADC counts; NaN before a tare with two frames): what tells a live amplifier from a frozen
        one, and a noise burst from the brake's physics."""

    def set_calibration(self, cal: ForceBeamCalibration) -> None:
        self.calibration = cal
        self._cached: ForceReading | None = None
        self._offset = cal.offset_counts
        self._span = cal.span_n_per_count
        self._limit_n = 1.5 * cal.rated_load_n

    def handle(self, msg: can.Message, now_s: float) -> None:
        v = self.rx.accept_fast(msg, now_s)
        if v is None:
            return
        raw, ov, af, sat = self._pick(v)
        self._raw = raw = int(raw)
        self._force_untared_n = f = (raw - self._offset) * self._span
        # the status bits (all clear on nearly every frame: one shared tuple, not three bool() calls)
        self._flags = _NO_FLAGS if not (ov or af or sat) else (bool(ov), bool(af), bool(sat))
        if self._taring:
            self._tare_sum += f
            self._tare_n_samples += 1
            prev = self._tare_prev_raw
            if prev is not None:
                self._tare_diff_sq += float(raw - prev) ** 2
                self._tare_diffs += 1
            self._tare_prev_raw = raw

    def begin_tare(self) -> None:
        """Start averaging the force (call at zero caliper pressure)."""
        self._taring = True
        self._tare_sum = 0.0
        self._tare_n_samples = 0
        self._tare_diff_sq = 0.0
        self._tare_diffs = 0
        self._tare_prev_raw = None

    def end_tare(self) -> float | None:
        """Set the tare to the mean force since ``begin_tare``; None (tare unchanged) if no frame came."""
        self._taring = False
        if self._tare_n_samples == 0:
            return None
        self.tare_n = self._tare_sum / self._tare_n_samples
        if self._tare_diffs > 0:
            self.tare_diff_rms_counts = math.sqrt(self._tare_diff_sq / self._tare_diffs)
        self._cached = None
        return self.tare_n

    def reading(self, now_s: float) -> ForceReading:
        rx = self.rx
        st = rx.stats
        stale = rx.is_stale(now_s)
        cached = self._cached
        key = (st.frames, self.tare_n)
        if cached is not None and cached.stale == stale and self._cached_key == key:
            return cached
        ov, af, sat = self._flags
        f = self._force_untared_n - self.tare_n
        implausible = not abs(f) <= self._limit_n
        # the derived fields once, for either build below (the two list the fields, not the rules)
        valid = not (stale or ov or af or sat or implausible or rx.counter_fault)
        errors = st.dlc_errors + st.repeated + st.range_errors + st.decode_errors  # RxStats.rejected
        implausible = implausible and f == f  # the flag: a NaN force is not "implausible", only not valid
        self._cached_key = key
        if _FAST_READING:  # ForceReading(...) below, by slot stores in its field order (see _FAST_READING)
            r = _new(ForceReading)
            r.t_s = st.last_rx_s
            r.force_n = f
            r.raw_counts = self._raw
            r.tare_n = self.tare_n
            r.valid = valid
            r.stale = stale
            r.overload = ov
            r.amp_fault = af
            r.adc_saturated = sat
            r.implausible = implausible
            r.counter_error = rx.counter_jump
            r.counter_fault = rx.counter_fault
            r.frames = st.frames
            r.errors = errors
            r.counter_errors = st.counter_errors
            self._cached = r
            return r
        self._cached = r = ForceReading(  # positionally: 3x cheaper than keywords for this many fields
            st.last_rx_s,  # t_s
            f,  # force_n
            self._raw,  # raw_counts
            self.tare_n,  # tare_n
            valid,  # valid
            stale,  # stale
            ov,  # overload
            af,  # amp_fault
            sat,  # adc_saturated
            implausible,  # implausible
            rx.counter_jump,  # counter_error
            rx.counter_fault,  # counter_fault
            st.frames,  # frames
            errors,  # errors (tests/drivers/test_reading_errors.py)
            st.counter_errors,  # counter_errors
        )
        return r
