"""A fast closed loop for tuning and benchmarking controllers without CAN: plant + sensors + estimator.

``run_brake(case, controller)`` brakes one wheelset from V0 with the demand law of the manoeuvres (8 bar
reached by a 1 s ramp), the controller between the estimate and the valve, until the roller stops. It is the
bench's ``--plant model`` option: the same physics as the simulated plant, the same estimator as the loop,
the sensors imitated at the contract's resolution, but no bus, no nodes and no phase logic — some ten times
faster than the full stack, so a whole matrix can be iterated on while tuning.

Plant. The model's real-time stepper when it is available (``rigctl.model.plant.RealtimeStepper``);
otherwise a reduced plant written here from the model's own contact and friction functions: roller and
wheelset inertias, per-wheel creep force (eq. 5), valve dead time + first-order lag with the vent-or-1–8-bar
range, and a brake torque proportional to caliper pressure (pad dynamics neglected). The slip mode is stiff
(eigenvalue ~1e4 1/s), so each 1 ms frame is advanced in sub-steps that are implicit in the creep force.

Sensors (defaults of ``configs/rig.yaml``'s ``sim:`` section and of ``drivers/rig.dbc``): encoders with
65536 counts per revolution (wheel every 1 ms, roller every 2 ms) and 0.3 count of interpolation noise, read
by the drivers' windowed speed estimator (≥ 4 ms and ≥ 32 counts); force beam with 2 N white noise behind a
200 Hz amplifier; valve pressure sensor with 0.01 bar noise every 2 ms. Then the loop's own
:class:`~rigctl.control.estimator.Estimator` builds the ``RigState`` the controller sees. Seeded: the same
case gives the same result.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from rigctl.antiskid.base import AntiskidController, ControllerContext
from rigctl.control.estimator import Estimator, EstimatorParams
from rigctl.control.interlocks import limit_pressure_bar
from rigctl.model.contact import creep_force, creepage, hertz_contact
from rigctl.model.friction import FrictionLaw, make_law
from rigctl.model.params import PlantParams

GRAVITY_MPS2 = 9.81
LOCK_FRACTION = 0.1
LOCK_MIN_ROLLER_MPS = 0.5


@dataclass(frozen=True)
class AdhesionStep:
    """μ0 on roller distance [from_m, to_m) since brake application (``to_m`` None = to the end)."""

    from_m: float
    to_m: float | None
    mu0: float


@dataclass(frozen=True)
class BrakeCase:
    """One braking run at rig scale."""

    v0_mps: float
    mass_kg: float
    mu0: float
    law: str = "fingberg"
    adhesion: tuple[AdhesionStep, ...] = ()
    demand_bar: float = 8.0
    ramp_s: float = 1.0
    max_brake_s: float = 120.0
    seed: int = 0

    def mu0_at(self, distance_m: float) -> float:
        mu0 = self.mu0
        for step in self.adhesion:
            if distance_m >= step.from_m and (step.to_m is None or distance_m < step.to_m):
                mu0 = step.mu0
        return mu0

    def demand_at(self, t_s: float) -> float:
        if self.ramp_s <= 0.0:
            return self.demand_bar
        return self.demand_bar * min(t_s / self.ramp_s, 1.0)


def brake_torque_per_bar_nm(params: PlantParams) -> float:
    """Brake torque per bar of caliper pressure once the pads touch: each caliper squeezes its disk with
    p·A_p from both sides, so count × 2 faces × μ_pad × p·A_p × r_b."""
    c = params.caliper
    return c.count * 2.0 * c.pad_mu * 1e5 * c.piston_area_m2 * c.braking_radius_m


def roller_equivalent_mass_kg(params: PlantParams, mass_kg: float) -> float:
    """Mass the roller surface decelerates like: the braked mass (flywheel by eq. 1) plus the fixed parts."""
    i = params.inertia
    r = params.geometry.roller_radius_m
    fixed = i.roller_inertia_kgm2 + i.drive_inertia_kgm2 + i.gearbox_inertia_kgm2 * i.gear_ratio**2
    if i.flywheel_inertia_kgm2 is None:
        flywheel_on_roller = mass_kg * r * r
    else:
        flywheel_on_roller = i.flywheel_inertia_kgm2 * i.gear_ratio**2
    return (fixed + flywheel_on_roller) / (r * r)


def wheel_f11_n(params: PlantParams, mass_kg: float) -> float:
    """Kalker f11 of one wheel at the static wheel load (or the configured override)."""
    c = params.contact
    if c.f11_override_n is not None:
        return c.f11_override_n
    n = mass_kg * c.gravity_mps2 / 2.0
    g = params.geometry
    return hertz_contact(
        n, g.wheel_radius_m, g.roller_radius_m, c.wheel_transverse_radius_m, c.roller_crown_radius_m,
        c.young_modulus_pa, c.poisson_ratio,
    ).f11_n


def controller_context(params: PlantParams, mass_kg: float, rate_hz: float = 1000.0) -> ControllerContext:
    """The constants a controller may know, from the rig config (what the loop hands ``reset``)."""
    return ControllerContext(
        wheel_radius_m=params.geometry.wheel_radius_m,
        wheel_inertia_kgm2=params.inertia.wheelset_inertia_kgm2,
        braking_radius_m=params.caliper.braking_radius_m,
        pad_mu=params.caliper.pad_mu,
        mass_kg=mass_kg,
        valve_min_bar=params.valve.min_regulated_bar,
        valve_max_bar=params.valve.max_regulated_bar,
        valve_time_constant_s=params.valve.time_constant_s,
        valve_dead_time_s=params.valve.dead_time_s,
        rate_hz=rate_hz,
    )


@dataclass
class PlantSample:
    """Ground truth after one frame."""

    t_s: float
    roller_speed_mps: float
    wheel_speed_mps: float
    roller_angle_rad: float
    wheel_angle_rad: float
    brake_force_n: float
    """Tangential pad force, total of all pads (what the beam measures): torque / r_b."""
    pressure_bar: float
    creepage: float
    distance_m: float


class ReducedPlant:
    """Roller + wheelset + valve + proportional brake, implicit in the stiff creep force (see module doc)."""

    def __init__(self, params: PlantParams, case: BrakeCase, frame_s: float = 1e-3, substeps: int = 8) -> None:
        self.p = params
        self.case = case
        self.frame_s = frame_s
        self.substeps = substeps
        self.r_w = params.geometry.wheel_radius_m
        self.r_r = params.geometry.roller_radius_m
        self.m_w = params.inertia.wheelset_inertia_kgm2 / self.r_w**2
        self.m_r = roller_equivalent_mass_kg(params, case.mass_kg)
        self.normal_n = case.mass_kg * params.contact.gravity_mps2 / 2.0
        self.f11 = wheel_f11_n(params, case.mass_kg)
        self.n_exp = params.contact.saturation_exponent
        self.floor = params.contact.creepage_speed_floor_mps
        self.k_t = brake_torque_per_bar_nm(params)
        self._laws: dict[float, FrictionLaw] = {}
        self._dead = deque([0.0] * max(round(params.valve.dead_time_s / frame_s), 0))
        self.tau = params.valve.time_constant_s
        self.t_s = 0.0
        self.v_r = case.v0_mps
        self.v_w = case.v0_mps
        self.th_r = 0.0
        self.th_w = 0.0
        self.p_bar = 0.0
        self.s_m = 0.0

    def law(self, mu0: float) -> FrictionLaw:
        law = self._laws.get(mu0)
        if law is None:
            law = self._laws[mu0] = make_law(self.case.law, mu0)
        return law

    def _force_pair(self, v_w: float, v_r: float, law: FrictionLaw) -> float:
        """Total creep force of both wheels (N), positive when braking."""
        xi = creepage(v_w, v_r, self.floor)
        return 2.0 * creep_force(xi, v_r - v_w, self.f11, self.normal_n, law, self.n_exp)

    def step(self, cmd_bar: float) -> PlantSample:
        cmd = limit_pressure_bar(cmd_bar)
        self._dead.append(cmd)
        target = self._dead.popleft()
        h = self.frame_s / self.substeps
        a = 1.0 - math.exp(-h / self.tau) if self.tau > 0 else 1.0
        law = self.law(self.case.mu0_at(self.s_m))
        torque = 0.0
        for _ in range(self.substeps):
            self.p_bar += a * (target - self.p_bar)
            t_brake = self.k_t * self.p_bar
            f = self._force_pair(self.v_w, self.v_r, law)
            # Linearise F in the slide velocity (v_r − v_w) for an implicit step of the stiff slip mode.
            eps = 1e-6
            dfds = (self._force_pair(self.v_w - eps, self.v_r, law) - f) / eps
            drive_w = f - t_brake / self.r_w
            acc_r = -f / self.m_r
            # Slide s = v_r − v_w: ds/dt = −f/m_r − (f − T/r)/m_w, with df = dfds·ds.
            inv = 1.0 / self.m_r + 1.0 / self.m_w
            ds = h * (acc_r - drive_w / self.m_w) / (1.0 + h * dfds * inv)
            df = dfds * ds
            v_r_new = max(self.v_r + h * (-(f + df) / self.m_r), 0.0)
            v_w_new = self.v_w + h * (f + df - t_brake / self.r_w) / self.m_w
            if v_w_new < 0.0 or (self.v_w <= 0.0 and t_brake / self.r_w >= f):
                v_w_new = 0.0  # the brake holds a stopped wheel (stick)
            self.th_r += 0.5 * h * (self.v_r + v_r_new) / self.r_r
            self.th_w += 0.5 * h * (self.v_w + v_w_new) / self.r_w
            self.s_m += 0.5 * h * (self.v_r + v_r_new)
            self.v_r, self.v_w = v_r_new, v_w_new
            torque = t_brake if self.v_w > 0.0 else min(t_brake, f * self.r_w)
        self.t_s += self.frame_s
        return PlantSample(
            t_s=self.t_s,
            roller_speed_mps=self.v_r,
            wheel_speed_mps=self.v_w,
            roller_angle_rad=self.th_r,
            wheel_angle_rad=self.th_w,
            brake_force_n=torque / self.p.caliper.braking_radius_m,
            pressure_bar=self.p_bar,
            creepage=creepage(self.v_w, self.v_r, self.floor),
            distance_m=self.s_m,
        )


@dataclass
class EncoderModel:
    """Whole counts of a sin/cos encoder (with interpolation noise) read by the drivers' window estimator."""

    counts_per_rev: int
    period_s: float
    noise_counts: float
    rng: np.random.Generator
    min_window_s: float = 0.004
    min_counts: int = 32
    max_window_s: float = 0.1
    _hist: deque[tuple[float, int]] = field(default_factory=deque)
    _next_s: float = 0.0
    omega_radps: float = 0.0

    def sample(self, t_s: float, angle_rad: float) -> None:
        if t_s + 1e-12 < self._next_s:
            return
        self._next_s += self.period_s
        c = math.floor(angle_rad / (2 * math.pi) * self.counts_per_rev + self.rng.normal(0.0, self.noise_counts))
        self._hist.append((t_s, c))
        while self._hist and self._hist[0][0] < t_s - self.max_window_s - 2 * self.period_s:
            self._hist.popleft()
        t1, c1 = self._hist[-1]
        for t0, c0 in reversed(self._hist):
            dt = t1 - t0
            if dt >= self.max_window_s or (dt >= self.min_window_s and abs(c1 - c0) >= self.min_counts):
                self.omega_radps = 2 * math.pi * (c1 - c0) / (self.counts_per_rev * dt)
                return
        t0, c0 = self._hist[0]
        if t1 - t0 >= self.max_window_s:
            self.omega_radps = 0.0


@dataclass
class HarnessSensors:
    encoder_counts_per_rev: int = 65536
    interpolation_noise_counts: float = 0.3
    force_noise_n: float = 2.0
    force_bandwidth_hz: float = 200.0
    pressure_noise_bar: float = 0.01


@dataclass
class RunTrace:
    """Per-frame values of one run (numpy arrays once finished)."""

    t_s: list[float] = field(default_factory=list)
    roller_mps: list[float] = field(default_factory=list)
    wheel_mps: list[float] = field(default_factory=list)
    distance_m: list[float] = field(default_factory=list)
    pressure_bar: list[float] = field(default_factory=list)
    cmd_bar: list[float] = field(default_factory=list)
    creepage: list[float] = field(default_factory=list)
    active: list[bool] = field(default_factory=list)


def run_brake(
    case: BrakeCase,
    controller: AntiskidController,
    *,
    params: PlantParams | None = None,
    sensors: HarnessSensors | None = None,
    frame_s: float = 1e-3,
    stop_speed_mps: float = 0.01,
    keep_trace: bool = False,
) -> tuple[dict[str, float], RunTrace | None]:
    """Brake ``case`` with ``controller`` from brake application to roller stop; metrics (and the trace)."""
    params = params or PlantParams()
    sensors = sensors or HarnessSensors()
    rng = np.random.default_rng(case.seed)
    plant = ReducedPlant(params, case, frame_s)
    ctx = controller_context(params, case.mass_kg, 1.0 / frame_s)
    controller.reset(ctx)
    est = Estimator(
        EstimatorParams(
            wheel_radius_m=params.geometry.wheel_radius_m,
            roller_radius_m=params.geometry.roller_radius_m,
            wheel_inertia_kgm2=params.inertia.wheelset_inertia_kgm2,
            braking_radius_m=params.caliper.braking_radius_m,
        )
    )
    enc_w = EncoderModel(sensors.encoder_counts_per_rev, 1e-3, sensors.interpolation_noise_counts, rng)
    enc_r = EncoderModel(sensors.encoder_counts_per_rev, 2e-3, sensors.interpolation_noise_counts, rng)
    beam_alpha = 1.0 - math.exp(-frame_s * 2 * math.pi * sensors.force_bandwidth_hz)
    beam_n = 0.0
    p_meas = 0.0
    v0 = case.v0_mps
    # Prime the encoders' windows at constant speed before the brake is applied.
    for k in range(-120, 0):
        t = k * frame_s
        enc_w.sample(t, v0 * t / params.geometry.wheel_radius_m)
        enc_r.sample(t, v0 * t / params.geometry.roller_radius_m)
    enc_w._next_s = 0.0
    enc_r._next_s = 0.0
    est.mark_brake_start(0.0)
    trace = RunTrace()
    sample = PlantSample(0.0, v0, v0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    max_creep = 0.0
    lock_s = 0.0
    travel_bar = 0.0
    cmd_travel_bar = 0.0
    prev_p = 0.0
    prev_cmd = 0.0
    active_s = 0.0
    n_frames = round(case.max_brake_s / frame_s)
    stopped = False
    for k in range(n_frames):
        t = k * frame_s
        enc_w.sample(t, sample.wheel_angle_rad)
        enc_r.sample(t, sample.roller_angle_rad)
        beam_n += beam_alpha * (sample.brake_force_n - beam_n)
        if k % 2 == 0:
            p_meas = sample.pressure_bar + rng.normal(0.0, sensors.pressure_noise_bar)
        state = est.update(
            t,
            wheel_omega_radps=enc_w.omega_radps,
            roller_omega_radps=enc_r.omega_radps,
            roller_angle_rad=sample.roller_angle_rad,
            brake_force_n=beam_n + rng.normal(0.0, sensors.force_noise_n),
            pressure_bar=p_meas,
            valid=True,
        )
        demand = limit_pressure_bar(case.demand_at(t))
        out = controller.update(state, demand)
        cmd = limit_pressure_bar(out.pressure_cmd_bar)
        est.pressure_cmd_bar = cmd
        sample = plant.step(cmd)
        if sample.roller_speed_mps > LOCK_MIN_ROLLER_MPS:
            max_creep = max(max_creep, sample.creepage)
            if sample.wheel_speed_mps < LOCK_FRACTION * sample.roller_speed_mps:
                lock_s += frame_s
        travel_bar += abs(sample.pressure_bar - prev_p)
        cmd_travel_bar += abs(cmd - prev_cmd)
        prev_p, prev_cmd = sample.pressure_bar, cmd
        if out.active:
            active_s += frame_s
        if keep_trace:
            trace.t_s.append(sample.t_s)
            trace.roller_mps.append(sample.roller_speed_mps)
            trace.wheel_mps.append(sample.wheel_speed_mps)
            trace.distance_m.append(sample.distance_m)
            trace.pressure_bar.append(sample.pressure_bar)
            trace.cmd_bar.append(cmd)
            trace.creepage.append(sample.creepage)
            trace.active.append(out.active)
        if sample.roller_speed_mps <= stop_speed_mps:
            stopped = True
            break
    metrics = {
        "t_stop_s": sample.t_s,
        "s_stop_m": sample.distance_m,
        "wheel_lock_s": lock_s,
        "max_creepage": max_creep,
        "valve_travel_bar": travel_bar,
        "cmd_travel_bar": cmd_travel_bar,
        "antiskid_active_s": active_s,
        "stopped": float(stopped),
    }
    return metrics, (trace if keep_trace else None)
