"""Proportional pressure valve (``VALVE_CMD`` out, ``VALVE_STATUS`` in).

The valve regulates 1–8 bar or vents; it cannot regulate in between. So a command is clamped and validated
here, whatever the controller asked: above 8 bar → 8; below 1 bar (including 0, negative, NaN or ±inf) →
vent. The range is the contract's (:data:`rigctl.can.limits.VALVE`), the law the interlocks' too.
An optional slew limit applies to rising and falling set-points within the regulated range; venting is never
limited (it is the safe direction). With a measured characteristic in the calibration file the set-point is
the one that gives the asked-for pressure (linear interpolation of the inverse).

A cycle without a new status frame returns the previous reading object with only its staleness re-judged, so
treat readings as read-only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import itemgetter
from typing import Any

import can
import numpy as np
from cantools.database.can import Database

from rigctl.base.slots import plain_slots
from rigctl.can.calibration import ValveCalibration
from rigctl.can.dbc import VALVE_CMD, VALVE_STATUS
from rigctl.can.limits import DEFAULT_STALE_FACTOR, VALVE
from rigctl.can.tx import TxChannel
from rigctl.can.validate import RxChannel
from rigctl.drivers.device import SingleMessageDevice

MIN_REGULATED_BAR = VALVE.min_regulated_bar
MAX_PRESSURE_BAR = VALVE.max_bar
"""The contract's valve range (:data:`rigctl.can.limits.VALVE`), bound here for the per-cycle path."""


@dataclass(slots=True)
class ValveReading:
    t_s: float
    pressure_bar: float
    """Measured caliper pressure (NaN before the first frame)."""
    supply_ok: bool
    vented: bool
    fault: bool
    """Any fault bit (coil, sensor, tracking) or the valve's own command timeout."""
    fault_coil: bool
    fault_sensor: bool
    fault_tracking: bool
    cmd_timeout: bool
    valid: bool
    stale: bool
    counter_error: bool
    counter_fault: bool
    """``RxChannel.counter_fault`` (counters enforced): the reading is not ``valid`` while it holds."""
    frames: int
    errors: int
    counter_errors: int


_FAST_READING = plain_slots(ValveReading)
"""``ValveReading`` is a plain slots class (pure Python; a compiled build's is native): ``Valve.reading``
builds it by ``object.__new__`` and a slot store per field, not the dataclass's ``__init__`` (~1k instructions
less, every valve frame). ``tests/drivers/test_fast_readings.py`` holds the two builds equal."""
_new: Any = object.__new__


@dataclass(frozen=True, slots=True)
class ValveSetpoint:
    setpoint_bar: float
    """What is sent: 0 when venting, else within [1, 8]."""
    vent: bool
    clamped: bool
    """The request was changed (clamped to 8, vented from (0, 1), NaN, or slew-limited)."""


_VENT = ValveSetpoint(0.0, True, clamped=False)
_VENT_CLAMPED = ValveSetpoint(0.0, True, clamped=True)
_MAX = ValveSetpoint(MAX_PRESSURE_BAR, False, clamped=True)
# Frozen, so these can be shared: building a frozen dataclass costs ~0.5 µs and this runs every cycle.

_SETTERS: tuple[Any, ...] = tuple(vars(ValveSetpoint).get(n) for n in ("setpoint_bar", "vent", "clamped"))
_FAST_SETPOINT = plain_slots(ValveSetpoint, ("setpoint_bar", "vent", "clamped"))
"""A regulated set-point built through its slots' own setters (pure Python only; a compiled build's native
class takes the constructor): a frozen dataclass's ``__init__`` sets each field through
``object.__setattr__`` (~5.6k instructions a build, cachegrind, CPython 3.11), this ~3.0k; it runs on nearly
every braking cycle (the anti-skid's command moves). ``tests/drivers/test_devices.py`` holds it equal to the
constructor."""
_SET_SETPOINT: Any = getattr(_SETTERS[0], "__set__", None)
_SET_VENT: Any = getattr(_SETTERS[1], "__set__", None)
_SET_CLAMPED: Any = getattr(_SETTERS[2], "__set__", None)


def clamp_pressure_command(p_bar: float) -> ValveSetpoint:
    """The rig's valve law (:meth:`rigctl.can.limits.ValveRange.limit`), without slew limit, with whether the
    request was changed: never above 8 bar; below 1 bar, NaN or ±inf vents."""
    p = VALVE.limit(p_bar)
    if p == 0.0:
        return _VENT if p_bar == 0.0 else _VENT_CLAMPED
    if p != p_bar:
        return _MAX
    if _FAST_SETPOINT:  # ValveSetpoint(p_bar, False, False), through the slots' setters (see above)
        sp = object.__new__(ValveSetpoint)
        _SET_SETPOINT(sp, p_bar)
        _SET_VENT(sp, False)
        _SET_CLAMPED(sp, False)
        return sp
    return ValveSetpoint(p_bar, False, False)


class Valve(SingleMessageDevice):
    def __init__(
        self,
        db: Database,
        calibration: ValveCalibration | None = None,
        *,
        rate_limit_bar_per_s: float | None = None,
        stale_factor: float = DEFAULT_STALE_FACTOR,
    ) -> None:
        self.rx = RxChannel(db.get_message_by_name(VALVE_STATUS), stale_factor=stale_factor)
        self._pick = itemgetter(
            *self.rx.indices(
                "Pressure", "SupplyOk", "Vented", "FaultCoil", "FaultSensor", "FaultTracking", "CmdTimeout"
            )
        )
        self.tx = TxChannel(db.get_message_by_name(VALVE_CMD))
        self.rate_limit_bar_per_s = rate_limit_bar_per_s
        self._inv: tuple[np.ndarray, np.ndarray] | None = None
        if calibration is not None and calibration.characteristic:
            pts = calibration.characteristic
            self._inv = (
                np.array([p.measured_bar for p in pts]),
                np.array([p.setpoint_bar for p in pts]),
            )
        self.last = _VENT
        self._last_t_s = math.nan
        self.clamp_events = 0
        self._p = math.nan
        self._flags = (False, False, False, False, False, False)
        self._cached: ValveReading | None = None
        self._cached_frames = -1

    # ---- command side
    def shape(self, p_bar: float, now_s: float) -> ValveSetpoint:
        """Clamp, characteristic and slew limit: the set-point that will be sent at ``now_s``."""
        if p_bar == 0.0:
            # vent (spin-up, settle, coast, release: most cycles of a run): what the lines below give for it
            # whatever the limits, the characteristic and the slew limit — the valve law vents 0 (it is
            # below the regulating range, or 0 itself, which ``== 0.0`` takes as vent), and neither the
            # characteristic nor the slew limit touches a vent (tests/drivers/test_devices.py)
            self.last = _VENT
            self._last_t_s = now_s
            return _VENT
        last = self.last
        r = self.rate_limit_bar_per_s
        if (
            r is None
            and self._inv is None
            and p_bar == last.setpoint_bar
            and type(p_bar) is type(last.setpoint_bar)
            and not (last.vent or last.clamped)
        ):
            # the regulated set-point of last cycle again: clamp_pressure_command would build an equal one
            self._last_t_s = now_s
            return last
        sp = clamp_pressure_command(p_bar)
        if not sp.vent and self._inv is not None:
            meas, cmd = self._inv
            target = float(np.interp(sp.setpoint_bar, meas, cmd))
            sp = ValveSetpoint(min(max(target, MIN_REGULATED_BAR), MAX_PRESSURE_BAR), False, sp.clamped)
        if r is not None and not sp.vent:
            dt = now_s - self._last_t_s
            prev = self.last.setpoint_bar if not self.last.vent else 0.0
            step = r * dt if dt == dt and dt > 0.0 else 0.0  # first call: start from vent
            p = sp.setpoint_bar
            limited = min(max(p, prev - step), prev + step)
            if limited != p:
                sp = ValveSetpoint(max(limited, MIN_REGULATED_BAR), False, clamped=True)
        if sp.clamped:
            self.clamp_events += 1
        self.last = sp
        self._last_t_s = now_s
        return sp

    def frame(self, sp: ValveSetpoint, now_s: float) -> can.Message:
        tx = self.tx
        tx.set("PressureSetpoint", sp.setpoint_bar)
        tx.values["Vent"] = 1 if sp.vent else 0
        return tx.build(now_s)

    # ---- status side
    def handle(self, msg: can.Message, now_s: float) -> None:
        v = self.rx.accept_fast(msg, now_s)
        if v is None:
            return
        p, supply, vented, coil, sensor, tracking, timeout = self._pick(v)
        self._p = float(p)
        self._flags = (bool(supply), bool(vented), bool(coil), bool(sensor), bool(tracking), bool(timeout))

    def reading(self, now_s: float) -> ValveReading:
        rx = self.rx
        st = rx.stats
        stale = rx.is_stale(now_s)
        cached = self._cached
        if cached is not None and self._cached_frames == st.frames and cached.stale == stale:
            return cached  # no frame since: the same reading (see the module docstring)
        supply, vented, coil, sensor, tracking, timeout = self._flags
        fault = coil or sensor or tracking or timeout
        # the derived fields once, for either build below (the two list the fields, not the rules)
        valid = not stale and not coil and not sensor and not rx.counter_fault
        errors = st.dlc_errors + st.repeated + st.range_errors + st.decode_errors  # RxStats.rejected
        self._cached_frames = st.frames
        if _FAST_READING:  # ValveReading(...) below, by slot stores in its field order (see _FAST_READING)
            r = _new(ValveReading)
            r.t_s = st.last_rx_s
            r.pressure_bar = self._p
            r.supply_ok = supply
            r.vented = vented
            r.fault = fault
            r.fault_coil = coil
            r.fault_sensor = sensor
            r.fault_tracking = tracking
            r.cmd_timeout = timeout
            r.valid = valid
            r.stale = stale
            r.counter_error = rx.counter_jump
            r.counter_fault = rx.counter_fault
            r.frames = st.frames
            r.errors = errors
            r.counter_errors = st.counter_errors
            self._cached = r
            return r
        self._cached = r = ValveReading(  # positionally: 3x cheaper than keywords for this many fields
            st.last_rx_s,  # t_s
            self._p,  # pressure_bar
            supply,  # supply_ok
            vented,  # vented
            fault,  # fault
            coil,  # fault_coil
            sensor,  # fault_sensor
            tracking,  # fault_tracking
            timeout,  # cmd_timeout
            valid,  # valid
            stale,  # stale
            rx.counter_jump,  # counter_error
            rx.counter_fault,  # counter_fault
            st.frames,  # frames
            errors,  # errors (tests/drivers/test_reading_errors.py)
            st.counter_errors,  # counter_errors
        )
        return r
