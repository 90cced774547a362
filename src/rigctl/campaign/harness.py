"""A fast closed loop for tuning and benchmarking controllers without CAN: plant + sensors + estimator.

``run_brake(case, controller)`` brakes one wheelset from V0 with the demand law of the manoeuvres (8 bar
reached by a 1 s ramp), the controller between the estimate and the valve, until the roller stops. It is the
bench's ``--plant model`` option: the same physics as the simulated plant, the same estimator as the loop,
the sensors imitated at the contract's resolution, but no bus, no nodes and no phase logic — some ten times
faster than the full stack, so a whole matrix can be iterated on while tuning.

Plant: the model's real-time stepper (``rigctl.model.stepper.RealtimeStepper``, the one the simulated plant
runs), with μ0 switched along the roller distance as the scenario's adhesion changes say.

Sensors (defaults of ``configs/rig.yaml``'s ``sim:`` section and of ``drivers/rig.dbc``): encoders at the
DBC's resolution and cycle times (wheel 65536 counts/rev every 1 ms, roller 131072 every 2 ms; read from the
contract, not repeated here) and 0.3 count of interpolation noise, read
by the drivers' windowed speed estimator (≥ 4 ms and ≥ 32 counts); force beam with 2 N white noise behind a
200 Hz amplifier; valve pressure sensor with 0.01 bar noise every 2 ms; the roller encoder's samples every
2 ms against the wheel's 1 ms, which reproduces the full stack's apparent slide of a decelerating wheelset
(|a| × 0.6–0.8 ms: the creepage the controllers see on the stack). Then the loop's own
:class:`~rigctl.control.estimator.Estimator` builds the ``RigState`` the controller sees. Seeded: the same
case gives the same result.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np

from rigctl.antiskid.base import AntiskidController, ControllerContext
from rigctl.campaign.figures import available_force_n, brake_figures
from rigctl.can.dbc import ROLLER_ENC, WHEEL_ENC, counts_per_rev, cycle_time_s, load_dbc
from rigctl.can.limits import VALVE_MAX_BAR
from rigctl.config import load_rig_config
from rigctl.control.estimator import Estimator, EstimatorParams
from rigctl.control.interlocks import limit_pressure_bar
from rigctl.model.friction import FrictionLaw, make_law
from rigctl.model.params import PlantParams
from rigctl.model.plant import PlantInputs
from rigctl.model.similitude import rig_mps_to_kmh
from rigctl.model.stepper import RealtimeStepper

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
    demand_bar: float = VALVE_MAX_BAR
    ramp_s: float = 1.0
    max_brake_s: float = 120.0
    seed: int = 0
    valve_lag_factor: float = 1.0
    """The plant's valve lag is the rig config's times this (the controller is not told)."""
    valve_dead_time_factor: float = 1.0
    """The plant's valve dead time is the rig config's times this (the controller is not told)."""
    noise_factor: float = 1.0
    """Encoder interpolation noise, force-beam noise and pressure-sensor noise are the defaults times this."""

    def plant_params(self, params: PlantParams) -> PlantParams:
        """``params`` with this case's valve variant (what the plant, and the oracle, really have)."""
        if self.valve_lag_factor == 1.0 and self.valve_dead_time_factor == 1.0:
            return params
        valve = params.valve.model_copy(
            update={
                "time_constant_s": params.valve.time_constant_s * self.valve_lag_factor,
                "dead_time_s": params.valve.dead_time_s * self.valve_dead_time_factor,
            }
        )
        return params.model_copy(update={"valve": valve})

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


def controller_context(params: PlantParams, mass_kg: float, rate_hz: float = 1000.0) -> ControllerContext:
    """The constants a controller may know (the same the loop hands ``reset``)."""
    return ControllerContext.from_plant(params, mass_kg, rate_hz)


@dataclass
class PlantSample:
    """Ground truth after one frame."""

    t_s: float
    roller_speed_mps: float
    wheel_speed_mps: float
    roller_angle_rad: float
    wheel_angle_rad: float
    brake_force_n: float
    """Brake force as the beam measures it (the model's ``brake_force_n``)."""
    pressure_bar: float
    creepage: float
    distance_m: float
    force_n: float = 0.0
    """True contact force of the wheelset (both wheels)."""


class StepperPlant:
    """The model's :class:`~rigctl.model.stepper.RealtimeStepper` with the case's μ0 along the distance."""

    def __init__(self, params: PlantParams, case: BrakeCase, frame_s: float = 1e-3) -> None:
        self.case = case
        self._laws: dict[float, FrictionLaw] = {}
        self.stepper = RealtimeStepper(params, case.mass_kg, self.law(case.mu0), frame_s=frame_s)
        self.stepper.reset(case.v0_mps)
        self._theta_r0 = 0.0
        self._min_bar = params.valve.min_regulated_bar
        self._s_origin_m: float | None = None

    def law(self, mu0: float) -> FrictionLaw:
        law = self._laws.get(mu0)
        if law is None:
            law = self._laws[mu0] = make_law(self.case.law, mu0)
        return law

    def step(self, cmd_bar: float) -> PlantSample:
        k = self.stepper.k
        tr = self.stepper.truth
        s_m = tr.roller_angle_rad * k.roller_radius_m
        if self._s_origin_m is None and cmd_bar >= self._min_bar:
            self._s_origin_m = s_m  # the simulated plant's convention: adhesion distance from the first
            # non-vent valve command (before it, the base μ0)
        mu0 = self.case.mu0 if self._s_origin_m is None else self.case.mu0_at(s_m - self._s_origin_m)
        self.stepper.set_law(self.law(mu0))
        tr = self.stepper.step(PlantInputs(pressure_cmd_bar=limit_pressure_bar(cmd_bar)))
        return PlantSample(
            t_s=tr.t_s,
            roller_speed_mps=tr.roller_speed_mps,
            wheel_speed_mps=tr.wheel_speed_mps,
            roller_angle_rad=tr.roller_angle_rad,
            wheel_angle_rad=tr.wheel_angle_rad,
            brake_force_n=tr.brake_force_n,
            pressure_bar=tr.caliper_pressure_bar,
            creepage=tr.creepage,
            distance_m=tr.roller_angle_rad * k.roller_radius_m,
            force_n=2.0 * tr.creep_force_n,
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
        c = math.floor(
            angle_rad / (2 * math.pi) * self.counts_per_rev + self.rng.normal(0.0, self.noise_counts)
        )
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


_DBC = load_dbc()


def _encoder_spec(message_name: str) -> tuple[int, float]:
    """(counts per revolution, cycle time s) of an encoder message of the contract."""
    return counts_per_rev(_DBC, message_name), cycle_time_s(_DBC.get_message_by_name(message_name))


@dataclass
class HarnessSensors:
    wheel_encoder: tuple[int, float] = field(default_factory=lambda: _encoder_spec(WHEEL_ENC))
    """(counts per revolution, sample period s) of the wheelset encoder: the DBC's WHEEL_ENC."""
    roller_encoder: tuple[int, float] = field(default_factory=lambda: _encoder_spec(ROLLER_ENC))
    """The same for the roller encoder (ROLLER_ENC)."""
    interpolation_noise_counts: float = 0.3
    force_noise_n: float = 2.0
    force_bandwidth_hz: float = 200.0
    pressure_noise_bar: float = 0.01
    roller_delay_frames: int = 0
    """Extra age of the roller's encoder samples against the wheel's, in model frames. The full stack's
    roller speed reads older than the wheel's (its frames every 2 ms against 1 ms, and their phase): a
    rolling, decelerating wheelset shows 0.6–0.8 ms × |a| of slide there, measured against the plant's truth;
    the harness's 2 ms roller period alone gives the same (0.6–0.75 ms), so no extra frame."""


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
    demand_bar: list[float] = field(default_factory=list)
    force_n: list[float] = field(default_factory=list)
    """True contact force of the wheelset (both wheels): the force used."""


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
    params = params or load_rig_config().plant
    sensors = sensors or HarnessSensors()
    if case.noise_factor != 1.0:
        f = case.noise_factor
        sensors = replace(
            sensors,
            interpolation_noise_counts=sensors.interpolation_noise_counts * f,
            force_noise_n=sensors.force_noise_n * f,
            pressure_noise_bar=sensors.pressure_noise_bar * f,
        )
    rng = np.random.default_rng(case.seed)
    plant = StepperPlant(case.plant_params(params), case, frame_s)
    ctx = controller_context(params, case.mass_kg, 1.0 / frame_s)  # the nominal rig: the controller's view
    controller.reset(ctx)
    est = Estimator(
        EstimatorParams(
            wheel_radius_m=params.geometry.wheel_radius_m,
            roller_radius_m=params.geometry.roller_radius_m,
            wheel_inertia_kgm2=params.inertia.wheelset_inertia_kgm2,
            braking_radius_m=params.caliper.braking_radius_m,
        )
    )
    enc_w = EncoderModel(*sensors.wheel_encoder, sensors.interpolation_noise_counts, rng)
    enc_r = EncoderModel(*sensors.roller_encoder, sensors.interpolation_noise_counts, rng)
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
    n_delay = sensors.roller_delay_frames
    roller_hist: deque[float] = deque(
        [-(n_delay - i) * v0 * frame_s / params.geometry.roller_radius_m for i in range(n_delay)],
        maxlen=n_delay + 1,
    )
    trace = RunTrace()
    figures_trace = RunTrace()  # what the bench's figures need, always kept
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
        roller_hist.append(sample.roller_angle_rad)
        enc_r.sample(t, roller_hist[0])
        beam_n += beam_alpha * (sample.brake_force_n - beam_n)
        if k % 2 == 0:
            p_meas = sample.pressure_bar + rng.normal(0.0, sensors.pressure_noise_bar)
        state = est.update(
            t,
            # what the encoder driver reports (EncoderReading.speed_mps = ω·r)
            wheel_speed_mps=enc_w.omega_radps * params.geometry.wheel_radius_m,
            roller_speed_mps=enc_r.omega_radps * params.geometry.roller_radius_m,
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
        figures_trace.t_s.append(sample.t_s)
        figures_trace.roller_mps.append(sample.roller_speed_mps)
        figures_trace.distance_m.append(sample.distance_m)
        figures_trace.pressure_bar.append(sample.pressure_bar)
        figures_trace.demand_bar.append(demand)
        figures_trace.force_n.append(sample.force_n)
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
        "valve_travel_bar": cmd_travel_bar,
        "pressure_travel_bar": travel_bar,
        "antiskid_active_s": active_s,
        "stopped": float(stopped),
        "v0_actual_kmh": rig_mps_to_kmh(case.v0_mps),
        "s_stop_norm_m": sample.distance_m,
    }
    ft = figures_trace
    metrics.update(
        brake_figures(
            np.asarray(ft.t_s),
            np.asarray(ft.pressure_bar),
            np.asarray(ft.demand_bar),
            np.asarray(ft.force_n),
            available_force_n(
                case,
                params,
                np.asarray(ft.t_s),
                np.asarray(ft.roller_mps),
                np.asarray(ft.distance_m),
                np.asarray(ft.demand_bar),
            ),
        )
    )
    if keep_trace:
        trace.demand_bar = ft.demand_bar
        trace.force_n = ft.force_n
    return metrics, (trace if keep_trace else None)
