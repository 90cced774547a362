"""Small building blocks shared by the controllers: filters, the valve's feasible set, reference speed.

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
    _alphas: dict[float, float] = field(init=False, repr=False, compare=False)
    """dt → the step's fraction ``1 − exp(−max(dt, 0)/tau_s)`` (a lockstep run has a few dozen distinct float
    dt; the adhesion controller runs seven filters a braking cycle), for ``_alphas_tau``."""
    _alphas_tau: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # set here, not as the fields' defaults: the compiled build (mypyc) leaves an ``init=False`` field's
        # default unset (``AttributeError: attribute '_alphas_tau' of 'LowPass' undefined``)
        self._alphas = {}
        self._alphas_tau = math.nan

    def update(self, x: float, dt_s: float) -> float:
        v = self.value
        tau = self.tau_s
        if not math.isfinite(v) or tau <= 0.0:
            self.value = x
            return x
        alphas = self._alphas
        if tau != self._alphas_tau:  # a new time constant (or the first step): the fractions are its own
            alphas.clear()
            self._alphas_tau = tau
        alpha = alphas.get(dt_s)  # ±0.0 share a key: both give 0.0
        if alpha is None:
            # max(dt_s, 0.0) written out: the same value, NaN included (never kept: NaN is no key)
            alpha = 1.0 - math.exp(-(0.0 if dt_s < 0.0 else dt_s) / tau)
            if dt_s == dt_s and len(alphas) < 256:
                alphas[dt_s] = alpha
        v += alpha * (x - v)
        self.value = v
        return v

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
        Only finite forces count: a NaN one made the plateau NaN and ``next`` raise ``StopIteration`` (the loop's
        estimator never passes one, a caller feeding states directly may).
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
    """The integral runs only while the model is within this of the wanted pressure (0 = always, as before):
    during a fill from vent the error is large for tens of ms and the integral wound up to ~0.3 bar, so the
    model — and the caliper — overshot the wanted level by that much before the pulses began (0.86 bar made
    for 0.75 wanted after every vent: a slide on rail whose peak needs 0.8). The steady pulses' ripple
    (≈ ``low_bar · min_dwell_s / tau_s``) stays within a band of 0.1 bar, so the mean stays exact."""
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
            top = self.max_bar
            cmd = top if top < wanted_bar else wanted_bar  # min(wanted_bar, top), written out (every cycle)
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
            # max(dt_s, 0.0) written out, as in LowPass.update
            self._model_bar += (cmd - self._model_bar) * (
                1.0 - math.exp(-(0.0 if dt_s < 0.0 else dt_s) / self.tau_s)
            )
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
