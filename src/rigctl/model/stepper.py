"""Real-time plant stepper: advances the rig by one control frame (default 1 ms) in scalar Python floats.

Per frame: valve (lag + dead time) → piston (backward Euler, eq. 2–3) → wheelset and roller by
``substeps`` linearly implicit (Rosenbrock–Euler) steps with the analytic 2×2 Jacobian. Two choices keep it
stable and chatter-free at standstill and when the wheel locks:

* the creepage denominator is sqrt(V² + V_floor²), so the creep force is a finite (stiff, implicitly
  integrated) viscous coupling near zero speed instead of a 0/0;
* both saturating forces are linearised with their secant where it is steeper than the tangent: the
  brake's regularised friction (eq. 4, χ = 1e6) with the larger of its tangent and its secant through the
  origin, the creep force's saturation with F/u instead of dF/du below ``SECANT_BELOW_MPS``. An implicit step then cannot carry the
  wheel through zero speed when the pads slide, nor across the creep curve's linear region when the roller
  drags a braked wheel near standstill — the two ways a tangent-linearised step chatters. (A linearly
  implicit Euler step stays first-order consistent for any such matrix: it is a W-method.)

Everything is plain ``math``: numpy's per-call overhead on 2-element arrays would exceed the frame budget.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from rigctl.model.adhesion import AdhesionTable
from rigctl.model.caliper import BAR_PA, pad_force_for_torque
from rigctl.model.compiled import LAW_IDS
from rigctl.model.friction import FrictionLaw
from rigctl.model.params import PlantParams
from rigctl.model.plant import PlantInputs, PlantTruth, rig_constants
from rigctl.model.valve import Valve

DEFAULT_SUBSTEPS = 4
SECANT_BELOW_MPS = 1.0
"""Below this roller speed the creep saturation is linearised with its secant (no chatter near standstill);
above, with its tangent, which integrates the onset of a slide accurately."""


_FINGBERG = LAW_IDS["fingberg"]
"""The default friction law (every shipped scenario's): its shape is written out in the sub-step loop, the
same expressions as ``Fingberg.f``/``Fingberg.df`` (``tests/model/test_realtime_stepper.py`` holds the two
paths equal bit for bit)."""


def _law_constants(
    law: FrictionLaw,
) -> tuple[float, Callable[[float], float], Callable[[float], float], float]:
    """(μ0, f, f', velocity scale) of ``law``: ``mu_scalar``/``dmu_dv_scalar`` inlined in the sub-step loop
    (two calls each, eight times a frame) with the law's own shape functions, so the same floats."""
    return law.mu0, law._f, law._df, law.velocity_scale_mps


class RealtimeStepper:
    """The plant advanced in fixed frames; ``truth`` is its state at the end of the last frame."""

    def __init__(
        self,
        params: PlantParams,
        mass_kg: float,
        law: FrictionLaw,
        frame_s: float = 1e-3,
        substeps: int | None = None,
        compiled: bool | None = None,
    ) -> None:
        if not frame_s > 0.0:
            raise ValueError(f"frame_s must be > 0 (got {frame_s})")
        self.params = params
        self.mass_kg = mass_kg
        self.frame_s = frame_s
        self.substeps = substeps if substeps is not None else DEFAULT_SUBSTEPS
        if self.substeps < 1:
            raise ValueError(f"substeps must be >= 1 (got {self.substeps})")
        self.k = rig_constants(params, mass_kg)
        self.valve = Valve(params.valve, frame_s)
        cp = params.caliper
        self._n_cal = cp.count
        self._rb = cp.braking_radius_m
        self._pad_mu = cp.pad_mu
        self._chi = cp.chi_n_per_mps
        self._area = cp.piston_area_m2
        self._stop_speed = params.counting.stop_speed_mps
        self.law = law
        self._law_c = _law_constants(law)
        self._law_id = LAW_IDS.get(law.name, -1)  # -1: a law registered later (no compiled shape)
        self._inline_shape = True
        """Write the default law's shape out in the sub-step loop (False: call it, as any other law)."""
        self._tables: dict[FrictionLaw, AdhesionTable] = {}
        self._adhesion = self._table(law)
        self._x_m = 0.0
        """Piston travel (``caliper.PistonState.x_m``); the pad force is ``_fn``."""
        self._fn = 0.0
        self._t = 0.0
        self._ww = 0.0
        self._wr = 0.0
        self._thw = 0.0
        self._thr = 0.0
        self._c = self._constants()
        self._pc = self._piston_constants()
        self._h = frame_s / self.substeps
        self._fracs = tuple(i / self.substeps for i in range(1, self.substeps + 1))
        self._ff = 0.0
        self._pressure = 0.0
        self.live = LiveState()
        """The state after the last frame, updated in place: what the simulated nodes read every frame."""
        self._truth: PlantTruth | None = None
        self._update_live()
        self._kernel: Callable[..., tuple[float, float, float, float]] | None = None
        """The compiled sub-step loop (``rigctl.model.compiled``), if asked for and numba is installed."""
        if compiled is None:
            from rigctl.model.compiled import wanted_by_environment

            compiled = wanted_by_environment()
        self.compiled = False
        if compiled:
            self.use_compiled(True)  # sets ``compiled`` (not read back here: after ``_kernel = None`` above,
            # mypy, and so a mypyc build, would take ``_kernel`` for None still)

    def use_compiled(self, on: bool = True) -> bool:
        """Switch the sub-step loop to numba's compiled one (same floats) or back; False if numba is missing."""
        if not on:
            self._kernel = None
        else:
            import numpy as np

            from rigctl.model.compiled import kernel

            self._kernel = kernel()
            self._c_array = np.array(self._c, dtype=np.float64)
        self.compiled = self._kernel is not None
        return self.compiled

    # -- public API -------------------------------------------------------------------------------
    def reset(self, speed_mps: float = 0.0, t_s: float = 0.0) -> PlantTruth:
        """Wheel rolling with the roller at ``speed_mps``, brake released, valve vented, angles zero."""
        self._t = t_s
        self._ww = speed_mps / self.k.wheel_radius_m
        self._wr = speed_mps / self.k.roller_radius_m
        self._thw = self._thr = 0.0
        self._x_m = 0.0
        self._fn = 0.0
        self.valve.reset(0.0)
        self._pressure = 0.0
        self._truth = None
        self._update_live()
        return self.truth

    def set_law(self, law: FrictionLaw) -> None:
        """Change adhesion mid-run (μ0 patches): takes effect from the next frame."""
        if law != self.law:
            if self._truth is None:
                self._truth = self._make_truth()  # the last frame's truth is the old law's
            self.law = law
            self._law_c = _law_constants(law)
            self._law_id = LAW_IDS.get(law.name, -1)  # -1: a law registered later (no compiled shape)
            self._adhesion = self._table(law)

    def _table(self, law: FrictionLaw) -> AdhesionTable:
        """The (lazy) adhesion table of ``law``, cached: scenarios switch between a few μ0 values."""
        table = self._tables.get(law)
        if table is None:
            if len(self._tables) >= 64:
                self._tables.pop(next(iter(self._tables)))
            table = AdhesionTable(law, self.k.f11_n, self.k.normal_force_n, self.k.saturation_exponent)
            self._tables[law] = table
        return table

    @property
    def truth(self) -> PlantTruth:
        """The full ground truth at the end of the last frame, built on first access after a frame (the
        adhesion peak, creep force and friction coefficient are not needed to advance the plant)."""
        truth = self._truth
        if truth is None:
            truth = self._truth = self._make_truth()
        return truth

    def step(self, inputs: PlantInputs) -> PlantTruth:
        """Advance one frame under ``inputs`` (held over the frame) and return the new truth."""
        self.advance(inputs)
        truth = self._truth = self._make_truth()
        return truth

    def advance(self, inputs: PlantInputs) -> None:
        """:meth:`step` without building the truth now: ``live`` is updated, :attr:`truth` is built when read
        (the simulated plant reads ``live`` every frame and the truth only when something logs it)."""
        h_frame = self.frame_s
        if inputs.brake_torque_cmd_nm is not None:
            fn1 = max(pad_force_for_torque(inputs.brake_torque_cmd_nm, self.params.caliper), 0.0)
            pressure = fn1 / self._area / BAR_PA
        else:
            pressure = self.valve.step(inputs.pressure_cmd_bar)
            # caliper.piston_step inlined, its frame constants precomputed (same expressions, same floats)
            area, a_c, kgap, den_c, k_pad, c_pad, gap, a_f, den_f = self._pc
            # max(v, 0.0) written out as the builtin decides it (v unless v < 0.0, i.e. 0.0 > v: the same object, NaN and
            # signed zeros included): a call of the builtin is ~1.3k instructions, every frame
            drive = area * (0.0 if pressure < 0.0 else pressure) * BAR_PA
            x0 = self._x_m
            x1 = (a_c * x0 + drive + kgap) / den_c
            if x1 > gap:
                fn1 = k_pad * (x1 - gap) + c_pad * (x1 - x0) / h_frame
                fn1 = 0.0 if fn1 < 0.0 else fn1  # max(fn1, 0.0), as above
            else:
                x1 = (a_f * x0 + drive) / den_f
                if x1 > gap:  # the free step would pass the gap but the contact step would not
                    x1 = gap
                x1 = 0.0 if x1 < 0.0 else x1  # max(x1, 0.0), as above
                fn1 = 0.0
            self._x_m = x1
        fn0 = self._fn
        h = self._h
        neg_h = -h
        # One tuple of the frame's constants (see _constants): a single object to fetch, not ~20 attributes.
        (
            r,
            big_r,
            jw,
            jr,
            f11,
            nload,
            nexp,
            fl2,
            inv_n,
            n_cal,
            rb,
            pmu,
            chi,
            nrb,
            c_slope,
            c11,
            c12,
            c21,
            c22,
        ) = self._c
        mu0, f_shape, df_shape, vscale = self._law_c  # μ(v) = μ0·f(|v|/scale) inlined (FrictionLaw.mu_scalar)
        tdrive = inputs.roller_drive_torque_nm
        v_secant = SECANT_BELOW_MPS
        ww, wr = self._ww, self._wr
        thw, thr = self._thw, self._thr
        dfn = fn1 - fn0
        kern = self._kernel if self._law_id >= 0 else None  # a plugin law: the Python loop
        fingberg = self._law_id == _FINGBERG and self._inline_shape
        if kern is not None:
            ww, wr, thw, thr = kern(
                self._c_array,
                self._law_id,
                mu0,
                vscale,
                fn0,
                fn1,
                h,
                self.substeps,
                tdrive,
                v_secant,
                ww,
                wr,
                thw,
                thr,
            )
        for frac in () if kern is not None else self._fracs:  # i / m for i = 1..m
            fn = fn0 + dfn * frac
            vw = ww * r
            vr = wr * big_r
            s = vr - vw
            d2 = vr * vr + fl2
            d = math.sqrt(d2)
            u = f11 * s / d
            us = abs(s) / vscale
            if fingberg:  # Fingberg.f and Fingberg.df written out (the default law: two calls less a step)
                du = 100.0 + us * us
                w = mu0 * (50.0 / du + 0.1 / (0.2 + us)) * nload
            else:
                w = mu0 * f_shape(us) * nload
            # dμ/dv · N exactly as FrictionLaw.dmu_dv_scalar (0 at v = 0, odd in v) times the load
            if s == 0.0:
                dmu_n = 0.0 * nload
            else:
                if fingberg:
                    dm = mu0 * (-100.0 * us / (du * du) - 0.1 / ((0.2 + us) * (0.2 + us))) / vscale
                else:
                    dm = mu0 * df_shape(us) / vscale
                dmu_n = (dm if s > 0.0 else -dm) * nload
            if w > 0.0:
                ratio = abs(u / w)
                if ratio < 1e8:
                    q = ratio**nexp
                    base = 1.0 + q
                    sec = base**-inv_n  # F/u
                    f = u * sec
                    if vr > v_secant or vr < -v_secant:
                        sec /= (
                            base  # tangent dF/du = (1+q)^(-1/n-1) away from standstill: accurate slide onset
                        )
                    dfdw = f * q / (base * w)
                    dfvw = -sec * f11 / d - dfdw * dmu_n
                    dfvr = sec * f11 * (1.0 / d - s * vr / (d2 * d)) + dfdw * dmu_n
                else:  # fully saturated (μ ≈ 0): F = ±μN, no dependence on ξ
                    f = math.copysign(w, u)
                    dmu = dmu_n * (1.0 if u > 0.0 else -1.0)
                    dfvw = -dmu
                    dfvr = dmu
            else:
                f = dfvw = dfvr = 0.0
            # brake (eq. 4) with secant-limited slope
            lim = pmu * fn
            z = ww * rb * chi
            den = lim * lim + z * z
            if lim > 0.0 and den > 0.0:
                sq = math.sqrt(den)
                ff = z * lim / sq
                tb = nrb * ff
                slope_t = c_slope * lim**3 / (den * sq)
                slope_s = tb / ww if ww != 0.0 else slope_t
                db = slope_t if slope_t > slope_s else slope_s
            else:
                tb = db = 0.0
            fw = (2.0 * f * r - tb) / jw
            fr = (-2.0 * f * big_r + tdrive) / jr
            a11 = 1.0 - h * (c11 * dfvw - db) / jw
            a12 = neg_h * (c12 * dfvr) / jw
            a21 = neg_h * (c21 * dfvw) / jr
            a22 = 1.0 + h * (c22 * dfvr) / jr
            det = a11 * a22 - a12 * a21
            dww = h * (a22 * fw - a12 * fr) / det
            dwr = h * (a11 * fr - a21 * fw) / det
            thw += h * (ww + 0.5 * dww)
            thr += h * (wr + 0.5 * dwr)
            ww += dww
            wr += dwr
        self._ww, self._wr, self._thw, self._thr = ww, wr, thw, thr
        self._fn = fn1
        self._t += h_frame
        self._pressure = pressure
        self._truth = None
        # _update_live, inlined (tests/sim/test_sim_speedups.py checks the two agree)
        lim = pmu * abs(fn1)
        z = ww * rb * chi
        if lim <= 0.0 or z == 0.0:
            ff = 0.0
        elif abs(z) <= lim:
            t = z / lim
            ff = z / math.sqrt(1.0 + t * t)
        else:
            t = lim / z
            ff = math.copysign(lim, z) / math.sqrt(1.0 + t * t)
        self._ff = ff
        live = self.live
        live.wheel_omega_radps = ww
        live.roller_omega_radps = wr
        live.wheel_angle_rad = thw
        live.roller_angle_rad = thr
        live.roller_speed_mps = wr * big_r
        live.caliper_pressure_bar = pressure
        live.brake_force_n = n_cal * ff

    # -- internals --------------------------------------------------------------------------------
    def _constants(self) -> tuple[float, ...]:
        """The frame's constants, each computed exactly as the expressions of :meth:`step` group them (the
        products are left-associative, so ``2.0 * r * r * x`` is ``(2.0 * r * r) * x`` bit for bit)."""
        k = self.k
        r, big_r = k.wheel_radius_m, k.roller_radius_m
        n_cal, rb, chi = self._n_cal, self._rb, self._chi
        return (
            r,
            big_r,
            k.wheelset_inertia_kgm2,
            k.roller_inertia_kgm2,
            k.f11_n,
            k.normal_force_n,
            k.saturation_exponent,
            k.speed_floor_mps**2,
            1.0 / k.saturation_exponent,
            n_cal,
            rb,
            self._pad_mu,
            chi,
            n_cal * rb,
            n_cal * rb * rb * chi,
            2.0 * r * r,
            2.0 * r * big_r,
            -2.0 * big_r * r,
            2.0 * big_r * big_r,
        )

    def _piston_constants(self) -> tuple[float, ...]:
        """The constant sub-expressions of ``caliper.piston_step`` over one frame, grouped as it groups them."""
        p, h_s = self.params.caliper, self.frame_s
        cs, kr = p.piston_drag_n_s_per_m, p.return_stiffness_n_per_m
        gap, k, c = p.clearance_m, p.pad_stiffness_n_per_m, p.pad_damping_n_s_per_m
        return (
            p.piston_area_m2,
            (cs + c) / h_s,
            k * gap,
            (cs + c) / h_s + kr + k,
            k,
            c,
            gap,
            cs / h_s,
            cs / h_s + kr,
        )

    def _update_live(self) -> None:
        """``live`` from the state (:meth:`advance` does the same inline): the roller speed and the brake
        force with the arithmetic of the truth (eq. 4 as ``caliper.pad_friction_force``, inlined)."""
        big_r = self._c[1]
        n_cal, rb, pmu, chi = self._c[9:13]
        ww, wr, fn = self._ww, self._wr, self._fn
        lim = pmu * abs(fn)
        z = ww * rb * chi
        if lim <= 0.0 or z == 0.0:
            ff = 0.0
        elif abs(z) <= lim:
            t = z / lim
            ff = z / math.sqrt(1.0 + t * t)
        else:
            t = lim / z
            ff = math.copysign(lim, z) / math.sqrt(1.0 + t * t)
        self._ff = ff
        live = self.live
        live.wheel_omega_radps = ww
        live.roller_omega_radps = wr
        live.wheel_angle_rad = self._thw
        live.roller_angle_rad = self._thr
        live.roller_speed_mps = wr * big_r
        live.caliper_pressure_bar = self._pressure
        live.brake_force_n = n_cal * ff

    def truth_values(self) -> tuple[Any, ...]:
        """:attr:`truth`'s values as a tuple in :class:`PlantTruth`'s field order, without building the object
        (the run log's ``/sim/truth`` row takes them so, once per plant frame); the object's if already built."""
        truth = self._truth
        if truth is not None:
            return tuple(vars(truth).values())
        return self._truth_values()

    def _make_truth(self) -> PlantTruth:
        return PlantTruth(*self._truth_values())

    def _truth_values(self) -> tuple[Any, ...]:
        # The same arithmetic as saturated_force / FrictionLaw.mu_scalar / brake_torque_nm, inlined; the
        # brake force is live's. In PlantTruth's field order (checked at import).
        r, big_r, _, _, f11, nload, nexp, fl2, _, n_cal, rb = self._c[:11]
        mu0, f_shape, _, vscale = self._law_c
        live = self.live
        ww, wr = self._ww, self._wr
        vw = ww * r
        vr = wr * big_r
        s = vr - vw
        d = math.sqrt(vr * vr + fl2)
        xi = s / d
        mu = mu0 * f_shape(abs(s) / vscale)
        w = mu * nload
        u = f11 * xi
        if w <= 0.0:
            f = 0.0
        else:
            ratio = abs(u / w)
            f = math.copysign(w, u) if ratio >= 1e8 else u / (1.0 + ratio**nexp) ** (1.0 / nexp)
        avr = abs(vr)
        return (
            self._t,
            ww,
            wr,
            self._thw,
            self._thr,
            vw,
            vr,
            xi,
            s,
            mu,
            mu0,
            f,
            nload,
            self._adhesion.peak_force(vr),
            self._pressure,
            self._fn,
            live.brake_force_n,
            n_cal * rb * self._ff,
            avr > self._stop_speed and abs(vw) < 0.01 * avr,
        )


@dataclass(slots=True)
class LiveState:
    """What the simulated nodes read every frame, one object the stepper updates in place (no allocation).
    Each field equals the :class:`PlantTruth` field of the same name for the last frame."""

    wheel_omega_radps: float = 0.0
    roller_omega_radps: float = 0.0
    wheel_angle_rad: float = 0.0
    roller_angle_rad: float = 0.0
    roller_speed_mps: float = 0.0
    caliper_pressure_bar: float = 0.0
    brake_force_n: float = 0.0


_TRUTH_FIELDS = (
    "t_s",
    "wheel_omega_radps",
    "roller_omega_radps",
    "wheel_angle_rad",
    "roller_angle_rad",
    "wheel_speed_mps",
    "roller_speed_mps",
    "creepage",
    "slide_velocity_mps",
    "mu",
    "mu0",
    "creep_force_n",
    "normal_force_n",
    "adhesion_limit_n",
    "caliper_pressure_bar",
    "pad_normal_force_n",
    "brake_force_n",
    "brake_torque_nm",
    "wheel_locked",
)
if (
    tuple(f.name for f in dataclasses.fields(PlantTruth)) != _TRUTH_FIELDS
):  # pragma: no cover - a model change
    raise ImportError("PlantTruth's fields changed: update RealtimeStepper._make_truth (positional)")
