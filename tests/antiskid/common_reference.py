"""``rigctl/antiskid/common.py`` as of ``f58b2e1`` (before issue 10's sixth pass), verbatim below this
docstring's first paragraph: the filters ``adhesion_reference.py`` is built from.

Small building blocks shared by the controllers: filters, the valve's feasible set, reference speed.

Each is a tiny stateful object with SI units in its names, so a controller reads as a composition of them and
each can be tested alone on synthetic inputs.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from rigctl.antiskid.base import ControllerContext
from rigctl.base.state import RigState
from rigctl.can.limits import VALVE_MAX_BAR, VALVE_MIN_BAR


@dataclass
class LowPass:
    """First-order low-pass with time constant ``tau_s``, discretised exactly for the measured ``dt_s``.

    The first sample initialises the output (no start-up transient from zero).
    """

    tau_s: float
    value: float = math.nan

    def update(self, x: float, dt_s: float) -> float:
        if not math.isfinite(self.value) or self.tau_s <= 0.0:
            self.value = x
        else:
            alpha = 1.0 - math.exp(-max(dt_s, 0.0) / self.tau_s)
            self.value += alpha * (x - self.value)
        return self.value

    def reset(self) -> None:
        self.value = math.nan


@dataclass
class RecentPeak:
    """The last ``window_s`` seconds of (force, creepage) samples, to find where the force peaked.

    Only read when the wheel falls over the peak (rare), so a plain deque scanned then is cheapest.
    """

    window_s: float
    _items: deque[tuple[float, float, float]] = field(default_factory=deque)

    def push(self, t_s: float, force_n: float, creepage: float) -> None:
        self._items.append((t_s, force_n, creepage))
        while self._items and self._items[0][0] < t_s - self.window_s:
            self._items.popleft()

    def peak_since(self, t_from_s: float, plateau: float = 0.99) -> tuple[float, float]:
        """(largest force, creepage where the force first came within ``plateau`` of it), from ``t_from_s``.

        The top of the creep-force curve is flat and the estimate noisy, so the creepage of the exact maximum
        is a poor guide; the first point on the plateau is the conservative one. NaNs if there is no sample.
        """
        samples = [(f, xi) for t, f, xi in self._items if t >= t_from_s and math.isfinite(f)]
        if not samples:
            return (math.nan, math.nan)
        f_max = max(f for f, _ in samples)
        # within (1 − plateau) of |f_max| below it: a negative force estimate (noise at the onset, a wheel
        # spun up by the roller) must not put the plateau above the maximum (a StopIteration here once)
        floor = f_max - (1.0 - plateau) * abs(f_max)
        xi_first = next(xi for f, xi in samples if f >= floor)
        return (f_max, xi_first)

    def clear(self) -> None:
        self._items.clear()


@dataclass
class ValveShaper:
    """Turns a wanted caliper pressure into a command the valve can carry out: vent, or 1–8 bar.

    Between vent and 1 bar the valve cannot regulate, so a wanted pressure there is produced on average by
    switching between vent and ``low_bar`` (pulse-density modulation). The shaper runs a first-order model of
    the caliper pressure (time constant ``tau_s``, the valve's lag) and commands ``low_bar`` while the model
    is below the wanted pressure, vent while above, each for at least ``min_dwell_s``. Because the lag is
    linear, the mean caliper pressure equals the mean command, so the average is right even when the model's
    time constant is not; the model only shapes the fill (full ``low_bar`` until the wanted level is reached)
    and keeps the ripple to about ``low_bar · min_dwell_s / tau_s`` (0.04 bar with 2 ms against 50 ms).

    A bang-bang on the model alone settles into a limit cycle whose duty is quantised by the dwell (at 0.8 bar
    wanted it made 0.786, 1.8 % low; at 0.2 bar 7 % high). So the switching decision also carries the
    integral of (wanted − model) over ``integral_tau_s``: a first-order sigma-delta that drives the mean of
    the modelled (hence, by linearity, of the real) pressure to the wanted value to ~0.1 %, whatever the
    valve's true lag and dead time.
    """

    min_bar: float = VALVE_MIN_BAR
    max_bar: float = VALVE_MAX_BAR
    low_bar: float = 1.0
    tau_s: float = 0.05
    min_dwell_s: float = 0.002
    vent_below_bar: float = 0.03
    integral_tau_s: float = 0.05
    integral_band_bar: float = 0.0
    _model_bar: float = 0.0
    _integral_bar: float = 0.0
    _cmd_bar: float = 0.0
    _dwell_s: float = 0.0

    def reset(self) -> None:
        self._model_bar = 0.0
        self._cmd_bar = 0.0
        self._dwell_s = 0.0
        self._integral_bar = 0.0

    @property
    def model_bar(self) -> float:
        """The shaper's estimate of the caliper pressure (without the valve's dead time)."""
        return self._model_bar

    def command(self, wanted_bar: float, dt_s: float) -> float:
        """The command for this cycle (0, or within [min_bar, max_bar])."""
        if not math.isfinite(wanted_bar) or wanted_bar < self.vent_below_bar:
            cmd = 0.0
            self._integral_bar = 0.0
        elif wanted_bar >= self.min_bar:
            cmd = min(wanted_bar, self.max_bar)
            self._integral_bar = 0.0
        else:
            err = wanted_bar - self._model_bar
            # integral (bar) of the model's error: bounded so that a change of the wanted level does not wind up
            lim = 0.5 * self.low_bar
            band = self.integral_band_bar
            if band <= 0.0 or -band < err < band:
                self._integral_bar = min(
                    max(self._integral_bar + err * dt_s / self.integral_tau_s, -lim), lim
                )
            if self._dwell_s < self.min_dwell_s and self._cmd_bar in (0.0, self.low_bar):
                cmd = self._cmd_bar
            else:
                cmd = self.low_bar if err + self._integral_bar > 0.0 else 0.0
        if cmd != self._cmd_bar:
            self._dwell_s = 0.0
        self._dwell_s += dt_s
        self._cmd_bar = cmd
        if self.tau_s > 0.0:
            self._model_bar += (cmd - self._model_bar) * (1.0 - math.exp(-max(dt_s, 0.0) / self.tau_s))
        else:  # an ideal valve (a rig config may say time_constant_s: 0): the pressure is the command
            self._model_bar = cmd
        return cmd


@dataclass
class ReferenceSpeed:
    """The speed the wheel would have if it rolled: the roller's, or estimated from the wheel alone.

    ``source="roller"`` uses the measured roller speed (the rig has it). ``source="wheel"`` does what a train
    must, knowing only its own axle: the reference follows the wheel whenever the wheel is not decelerating
    faster than the vehicle can, and otherwise falls at the vehicle's deceleration — taken from the measured
    adhesion force over the braked mass (F/M, filtered) plus a margin, so the estimate is never above the true
    speed for long and never tracks a sliding wheel down. A slide is recognised by the wheel falling away from
    this slope; when the wheel re-accelerates above the reference (recovery), the reference snaps up to it.
    """

    source: str = "roller"
    mass_kg: float = 96.0
    decel_margin: float = 1.15
    decel_floor_mps2: float = 0.3
    decel_max_mps2: float = 6.0
    _v_mps: float = math.nan
    _decel: LowPass = field(default_factory=lambda: LowPass(0.02))

    def reset(self) -> None:
        self._v_mps = math.nan
        self._decel.reset()

    def update(self, state: RigState, adhesion_force_n: float) -> float:
        if self.source == "roller":
            self._v_mps = state.roller_speed_mps
            return self._v_mps
        v_w = state.wheel_speed_mps
        if not math.isfinite(self._v_mps):
            self._v_mps = v_w
            return v_w
        decel = self._decel.update(max(adhesion_force_n, 0.0) / self.mass_kg, state.dt_s)
        slope = min(max(decel * self.decel_margin, self.decel_floor_mps2), self.decel_max_mps2)
        self._v_mps = max(v_w, self._v_mps - slope * state.dt_s, 0.0)
        return self._v_mps


def effective_wheel_mass_kg(ctx: ControllerContext) -> float:
    """The wheelset's rotary inertia seen at the contact, J_w / r² (kg)."""
    return ctx.wheel_inertia_kgm2 / ctx.wheel_radius_m**2


def observed_adhesion_force_n(ctx: ControllerContext, state: RigState) -> float:
    """Adhesion-force observer on the wheelset: total contact force of both wheels (N).

    The wheelset's balance is J_w·dω/dt = F·r − T_brake (F pushes the wheel on, the brake holds it back), so
    F = (T_brake + J_w·dω/dt) / r with dω/dt signed (negative while braking); the issue's
    F ≈ (T_brake − J_w·dω/dt)/r is the same with dω/dt counted as a deceleration. With ω = v_w / r this is
    T/r + (J_w/r²)·a_w: the wheel's own inertia is what separates the measured brake torque from the contact
    force while the wheel slows faster than the roller (a slide) or spins back up (recovery).
    """
    return state.brake_torque_nm / ctx.wheel_radius_m + effective_wheel_mass_kg(ctx) * state.wheel_accel_mps2
