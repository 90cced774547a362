"""State estimation: from the drivers' physical readings to the :class:`RigState` every controller sees.

Speeds come from the encoder drivers as surface speeds (``EncoderReading.speed_mps``: the drivers handle
quantisation and are the one place ω becomes m/s); accelerations are filtered
derivatives (first-order low-pass on Δv/Δt, time constant ``accel_tau_s``: a 1 ms difference of a quantised
speed is mostly noise). The adhesion force follows from the wheelset's moment balance,
J_w·dω_w/dt = F_x·r − T_b, so F_x = (T_b + J_w·dω_w/dt) / r with dω_w/dt signed (negative while braking).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from rigctl.base.slots import plain_slots
from rigctl.base.state import RigState

_STATE_FIELDS = tuple(f.name for f in fields(RigState))
_FAST_STATE = plain_slots(RigState)
"""``RigState`` is a plain slots class (pure Python; a compiled build's is native): :meth:`Estimator.update`
builds it by ``object.__new__`` and a slot store per field, ~1k instructions a cycle less than the dataclass's
``__init__`` (cachegrind, CPython 3.11). ``tests/control/test_estimator.py`` holds the two builds equal."""
_new: Any = object.__new__


@dataclass(frozen=True, slots=True)
class EstimatorParams:
    wheel_radius_m: float
    roller_radius_m: float
    wheel_inertia_kgm2: float
    braking_radius_m: float
    accel_tau_s: float = 0.005
    creepage_speed_floor_mps: float = 0.3
    """Below this roller speed creepage is reported as 0: the ratio is meaningless near standstill."""


class Estimator:
    def __init__(self, p: EstimatorParams) -> None:
        self.p = p
        self._t_prev: float | None = None
        self._v_wheel_prev = 0.0
        self._v_roller_prev = 0.0
        self._a_wheel = 0.0
        self._a_roller = 0.0
        self._brake_angle0: float | None = None
        self.pressure_cmd_bar = 0.0

    def mark_brake_start(self, roller_angle_rad: float) -> None:
        """Distance counts from here (the first cycle of the brake phase)."""
        self._brake_angle0 = roller_angle_rad

    def update(
        self,
        t_s: float,
        *,
        wheel_speed_mps: float,
        roller_speed_mps: float,
        roller_angle_rad: float,
        brake_force_n: float,
        pressure_bar: float,
        valid: bool,
    ) -> RigState:
        p = self.p
        v_w = wheel_speed_mps
        v_r = roller_speed_mps
        dt = 0.0 if self._t_prev is None else t_s - self._t_prev
        if dt > 0.0:
            k = dt / (p.accel_tau_s + dt)
            self._a_wheel += k * ((v_w - self._v_wheel_prev) / dt - self._a_wheel)
            self._a_roller += k * ((v_r - self._v_roller_prev) / dt - self._a_roller)
        self._t_prev = t_s
        self._v_wheel_prev = v_w
        self._v_roller_prev = v_r

        slide = v_r - v_w
        creep = slide / v_r if v_r > p.creepage_speed_floor_mps else 0.0
        torque = brake_force_n * p.braking_radius_m
        alpha_w = self._a_wheel / p.wheel_radius_m
        f_adh = (torque + p.wheel_inertia_kgm2 * alpha_w) / p.wheel_radius_m
        dist = (
            0.0 if self._brake_angle0 is None else (roller_angle_rad - self._brake_angle0) * p.roller_radius_m
        )
        ok = valid and math.isfinite(v_w + v_r + brake_force_n + pressure_bar)
        if _FAST_STATE:  # RigState(...) below, by slot stores in its field order (see _FAST_STATE)
            st: RigState = _new(RigState)
            st.t_s = t_s
            st.dt_s = dt
            st.wheel_speed_mps = v_w
            st.roller_speed_mps = v_r
            st.wheel_accel_mps2 = self._a_wheel
            st.roller_accel_mps2 = self._a_roller
            st.creepage = creep
            st.slide_velocity_mps = slide
            st.brake_force_n = brake_force_n
            st.brake_torque_nm = torque
            st.pressure_bar = pressure_bar
            st.pressure_cmd_bar = self.pressure_cmd_bar
            st.adhesion_force_n = f_adh
            st.distance_m = dist
            st.valid = ok
            return st
        # positional: this runs every cycle, and keyword construction of 15 fields costs noticeably more
        return RigState(
            t_s,
            dt,
            v_w,
            v_r,
            self._a_wheel,
            self._a_roller,
            creep,
            slide,
            brake_force_n,
            torque,
            pressure_bar,
            self.pressure_cmd_bar,
            f_adh,
            dist,
            ok,
        )
