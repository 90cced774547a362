"""Calibration procedures: force beam (zero, span with a known load) and valve (step sweep over 1–8 bar).

Both keep rigctl's heartbeat going (state CALIBRATING) so the nodes see a live controller, average over a
settled window, and return a new :class:`~rigctl.can.calibration.Calibration` for the caller to save —
the drivers read it on the next run.
"""

from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Callable

from rigctl.base.errors import RigctlError
from rigctl.can.calibration import Calibration, ValveCalibration, ValvePoint
from rigctl.can.limits import VALVE
from rigctl.control.backend import Backend
from rigctl.drivers.hardware import RigCommand, RigReadings
from rigctl.drivers.safety import ControllerState


class CalibrationError(RigctlError):
    """A calibration step could not be completed (no frames, unstable reading, rig not at rest)."""


def _now_iso() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def _hold(
    b: Backend,
    seconds: float,
    pressure_bar: float,
    period_s: float,
    sample: Callable[[RigReadings], float] | None = None,
) -> list[float]:
    """Command ``pressure_bar`` (drive off) for ``seconds``; return ``sample(reading)`` of every fresh cycle."""
    cmd = RigCommand(pressure_cmd_bar=pressure_bar, controller_state=int(ControllerState.CALIBRATING))
    out: list[float] = []
    for r in b.hold(cmd, seconds, period_s):
        if r.safety.estop:
            raise CalibrationError("e-stop latched during calibration")
        if sample is not None:
            x = sample(r)
            if math.isfinite(x):
                out.append(x)
    return out


def _raw_force(r: RigReadings) -> float:
    return float(r.force.raw_counts) if r.force.valid and not r.force.stale else math.nan


def calibrate_force(
    b: Backend,
    cal: Calibration,
    *,
    reference_load_n: float | None,
    apply_load: Callable[[float], None],
    average_s: float = 1.0,
    period_s: float = 0.001,
) -> Calibration:
    """Zero at no load; then, with ``reference_load_n`` on the beam (``apply_load`` asks the operator, or the
    simulated plant hangs it), the span. Without a reference load only the zero is updated."""
    _hold(b, 0.2, 0.0, period_s)
    zero = _hold(b, average_s, 0.0, period_s, _raw_force)
    if len(zero) < 10:
        raise CalibrationError("no force-beam frames at zero load")
    offset = sum(zero) / len(zero)
    fb = cal.force_beam.model_copy(update={"offset_counts": offset, "date": _now_iso()})
    if reference_load_n is not None:
        apply_load(reference_load_n)
        _hold(b, 0.3, 0.0, period_s)
        loaded = _hold(b, average_s, 0.0, period_s, _raw_force)
        apply_load(0.0)
        if len(loaded) < 10:
            raise CalibrationError("no force-beam frames under the reference load")
        delta = sum(loaded) / len(loaded) - offset
        if abs(delta) < 100:
            raise CalibrationError(
                f"the reference load moved the reading by only {delta:.0f} counts: is it on?"
            )
        fb = fb.model_copy(
            update={"span_n_per_count": reference_load_n / delta, "reference_load_n": reference_load_n}
        )
    return cal.model_copy(update={"force_beam": fb})


def calibrate_valve(
    b: Backend,
    cal: Calibration,
    *,
    setpoints_bar: list[float],
    settle_s: float = 0.5,
    average_s: float = 0.3,
    period_s: float = 0.001,
) -> Calibration:
    """Step the valve through ``setpoints_bar`` at standstill and record the settled caliper pressure."""
    pts: list[ValvePoint] = []
    hw = b.hw
    saved_inverse = hw.valve._inv
    hw.valve._inv = None  # sweep the raw set-points: the old characteristic must not shape them
    try:
        for sp in sorted(setpoints_bar):
            if not VALVE.regulates(sp):
                raise CalibrationError(
                    f"set-point {sp} bar outside the valve's regulated range "
                    f"{VALVE.min_regulated_bar:g}–{VALVE.max_bar:g} bar"
                )
            _hold(b, settle_s, sp, period_s)
            xs = _hold(
                b,
                average_s,
                sp,
                period_s,
                lambda r: r.valve.pressure_bar if r.valve.valid and not r.valve.stale else math.nan,
            )
            if len(xs) < 5:
                raise CalibrationError(f"no valve status frames at {sp} bar")
            pts.append(ValvePoint(setpoint_bar=sp, measured_bar=max(0.0, sum(xs) / len(xs))))
    finally:
        _hold(b, 0.2, 0.0, period_s)
        hw.valve._inv = saved_inverse
    valve = ValveCalibration(characteristic=pts, date=_now_iso())
    return cal.model_copy(update={"valve": valve})
