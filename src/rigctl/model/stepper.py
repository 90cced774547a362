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

import math

from rigctl.model.adhesion import AdhesionTable
from rigctl.model.caliper import BAR_PA, PistonState, pad_force_for_torque, pad_friction_force, piston_step
from rigctl.model.contact import saturated_force
from rigctl.model.friction import FrictionLaw
from rigctl.model.params import PlantParams
from rigctl.model.plant import PlantInputs, PlantTruth, rig_constants
from rigctl.model.valve import Valve

DEFAULT_SUBSTEPS = 4
SECANT_BELOW_MPS = 1.0
"""Below this roller speed the creep saturation is linearised with its secant (no chatter near standstill);
above, with its tangent, which integrates the onset of a slide accurately."""


class RealtimeStepper:
    """The plant advanced in fixed frames; ``truth`` is its state at the end of the last frame."""

    def __init__(
        self,
        params: PlantParams,
        mass_kg: float,
        law: FrictionLaw,
        frame_s: float = 1e-3,
        substeps: int | None = None,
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
        self._tables: dict[FrictionLaw, AdhesionTable] = {}
        self._adhesion = self._table(law)
        self._piston = PistonState()
        self._fn = 0.0
        self._t = 0.0
        self._ww = 0.0
        self._wr = 0.0
        self._thw = 0.0
        self._thr = 0.0
        self._truth = self._make_truth(0.0)

    # -- public API -------------------------------------------------------------------------------
    def reset(self, speed_mps: float = 0.0, t_s: float = 0.0) -> PlantTruth:
        """Wheel rolling with the roller at ``speed_mps``, brake released, valve vented, angles zero."""
        self._t = t_s
        self._ww = speed_mps / self.k.wheel_radius_m
        self._wr = speed_mps / self.k.roller_radius_m
        self._thw = self._thr = 0.0
        self._piston = PistonState()
        self._fn = 0.0
        self.valve.reset(0.0)
        self._truth = self._make_truth(0.0)
        return self._truth

    def set_law(self, law: FrictionLaw) -> None:
        """Change adhesion mid-run (μ0 patches): takes effect from the next frame."""
        if law != self.law:
            self.law = law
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
        return self._truth

    def step(self, inputs: PlantInputs) -> PlantTruth:
        """Advance one frame under ``inputs`` (held over the frame) and return the new truth."""
        h_frame = self.frame_s
        if inputs.brake_torque_cmd_nm is not None:
            fn1 = max(pad_force_for_torque(inputs.brake_torque_cmd_nm, self.params.caliper), 0.0)
            pressure = fn1 / self._area / BAR_PA
        else:
            pressure = self.valve.step(inputs.pressure_cmd_bar)
            self._piston = piston_step(self._piston, pressure, h_frame, self.params.caliper)
            fn1 = self._piston.pad_force_n
        fn0 = self._fn
        m = self.substeps
        h = h_frame / m
        k = self.k
        r, big_r = k.wheel_radius_m, k.roller_radius_m
        jw, jr = k.wheelset_inertia_kgm2, k.roller_inertia_kgm2
        f11, nload, nexp, fl2 = k.f11_n, k.normal_force_n, k.saturation_exponent, k.speed_floor_mps**2
        inv_n = 1.0 / nexp
        n_cal, rb, pmu, chi = self._n_cal, self._rb, self._pad_mu, self._chi
        mu_f, dmu_f = self.law.mu_scalar, self.law.dmu_dv_scalar
        tdrive = inputs.roller_drive_torque_nm
        v_secant = SECANT_BELOW_MPS
        ww, wr = self._ww, self._wr
        thw, thr = self._thw, self._thr
        for i in range(1, m + 1):
            fn = fn0 + (fn1 - fn0) * (i / m)
            vw = ww * r
            vr = wr * big_r
            s = vr - vw
            d2 = vr * vr + fl2
            d = math.sqrt(d2)
            u = f11 * s / d
            w = mu_f(s) * nload
            ratio = abs(u / w) if w > 0.0 else 0.0
            if w > 0.0 and ratio < 1e8:
                q = ratio**nexp
                base = 1.0 + q
                sec = base**-inv_n  # F/u
                f = u * sec
                if vr > v_secant or vr < -v_secant:
                    sec /= base  # tangent dF/du = (1+q)^(-1/n-1) away from standstill: accurate slide onset
                dfdw = f * q / (base * w)
                dmu = dmu_f(s) * nload
                dfvw = -sec * f11 / d - dfdw * dmu
                dfvr = sec * f11 * (1.0 / d - s * vr / (d2 * d)) + dfdw * dmu
            elif w > 0.0:  # fully saturated (μ ≈ 0): F = ±μN, no dependence on ξ
                f = math.copysign(w, u)
                dmu = dmu_f(s) * nload * (1.0 if u > 0.0 else -1.0)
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
                tb = n_cal * rb * ff
                slope_t = n_cal * rb * rb * chi * lim**3 / (den * sq)
                slope_s = tb / ww if ww != 0.0 else slope_t
                db = slope_t if slope_t > slope_s else slope_s
            else:
                tb = db = 0.0
            fw = (2.0 * f * r - tb) / jw
            fr = (-2.0 * f * big_r + tdrive) / jr
            a11 = 1.0 - h * (2.0 * r * r * dfvw - db) / jw
            a12 = -h * (2.0 * r * big_r * dfvr) / jw
            a21 = -h * (-2.0 * big_r * r * dfvw) / jr
            a22 = 1.0 + h * (2.0 * big_r * big_r * dfvr) / jr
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
        self._truth = self._make_truth(pressure)
        return self._truth

    # -- internals --------------------------------------------------------------------------------
    def _make_truth(self, pressure_bar: float) -> PlantTruth:
        k = self.k
        vw = self._ww * k.wheel_radius_m
        vr = self._wr * k.roller_radius_m
        s = vr - vw
        d = math.sqrt(vr * vr + k.speed_floor_mps**2)
        xi = s / d
        mu = self.law.mu_scalar(s)
        w = mu * k.normal_force_n
        f = saturated_force(k.f11_n * xi, w, k.saturation_exponent)
        fn = self._fn
        ff = pad_friction_force(self._ww * self._rb, fn, self._pad_mu, self._chi)
        moving = abs(vr) > self._stop_speed
        return PlantTruth(
            t_s=self._t,
            wheel_omega_radps=self._ww,
            roller_omega_radps=self._wr,
            wheel_angle_rad=self._thw,
            roller_angle_rad=self._thr,
            wheel_speed_mps=vw,
            roller_speed_mps=vr,
            creepage=xi,
            slide_velocity_mps=s,
            mu=mu,
            mu0=self.law.mu0,
            creep_force_n=f,
            normal_force_n=k.normal_force_n,
            adhesion_limit_n=self._adhesion.peak_force(vr),
            caliper_pressure_bar=pressure_bar,
            pad_normal_force_n=fn,
            brake_force_n=self._n_cal * ff,
            brake_torque_nm=self._n_cal * self._rb * ff,
            wheel_locked=moving and abs(vw) < 0.01 * abs(vr),
        )
