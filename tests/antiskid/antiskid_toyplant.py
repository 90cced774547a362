"""A deliberately small wheel-on-roller plant for controller unit tests (not the project's model).

It has what makes anti-skid hard and nothing else: a creep-force curve that rises steeply, peaks at a small
creepage and falls with sliding velocity; a light wheelset; a valve with dead time, first-order lag and the
vent-or-1–8-bar range. The roller keeps a constant speed (the vehicle is much heavier than the wheelset), so
a test can check that a controller finds and holds the known peak force.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

from rigctl.antiskid.base import AntiskidController, ControllerContext
from rigctl.base.state import RigState

CTX = ControllerContext(
    wheel_radius_m=0.092,
    wheel_inertia_kgm2=0.0316,
    braking_radius_m=0.0725,
    pad_mu=0.4,
    mass_kg=96.0,
)


@dataclass
class ToyPlant:
    mu0: float = 0.4
    normal_force_n: float = 2 * 96.0 * 9.81 / 2  # both wheels together: 96 kg axle on two wheels
    speed_mps: float = 10.0
    f11_n: float = 1.0e6
    """Creep stiffness of both wheels together (N per unit creepage)."""
    mu_slide_ratio: float = 0.35
    mu_slope_per_mps: float = 6.15
    """μ = μ0·(a + (1 − a)/(1 + c·v_slide)): falls 4 % of μ0 per cm/s near zero (like the paper's tables)
    towards a·μ0 in full sliding (Fingberg's 0.134/0.4)."""
    torque_per_bar_nm: float = 4.66
    valve_tau_s: float = 0.05
    valve_dead_s: float = 0.01
    substeps: int = 20
    wheel_speed_mps: float = 10.0
    pressure_bar: float = 0.0
    t_s: float = 0.0
    _queue: deque[float] = field(default_factory=deque)

    def force_n(self, slide_mps: float) -> float:
        a = self.mu_slide_ratio
        mu = self.mu0 * (a + (1.0 - a) / (1.0 + self.mu_slope_per_mps * abs(slide_mps)))
        xi = slide_mps / self.speed_mps
        x = self.f11_n * xi / (mu * self.normal_force_n)
        return mu * self.normal_force_n * x / math.sqrt(1.0 + x * x)

    def peak_force_n(self) -> float:
        return max(self.force_n(self.speed_mps * k * 1e-5) for k in range(1, 2000))

    def step(self, cmd_bar: float, dt_s: float = 1e-3) -> RigState:
        n_dead = max(round(self.valve_dead_s / dt_s), 1)
        self._queue.append(cmd_bar)
        target = self._queue.popleft() if len(self._queue) > n_dead else 0.0
        h = dt_s / self.substeps
        v_w0 = self.wheel_speed_mps
        m_w = CTX.wheel_inertia_kgm2 / CTX.wheel_radius_m**2
        torque = 0.0
        for _ in range(self.substeps):
            self.pressure_bar += (target - self.pressure_bar) * (1 - math.exp(-h / self.valve_tau_s))
            torque = self.torque_per_bar_nm * self.pressure_bar if self.wheel_speed_mps > 0 else 0.0
            f = self.force_n(self.speed_mps - self.wheel_speed_mps)
            # Semi-implicit in the stiff creep term: linearise the force about the current slide.
            dfdv = (self.force_n(self.speed_mps - self.wheel_speed_mps + 1e-5) - f) / 1e-5
            acc = (f - torque / CTX.wheel_radius_m) / m_w
            self.wheel_speed_mps += h * acc / (1.0 + h * dfdv / m_w)
            self.wheel_speed_mps = max(self.wheel_speed_mps, 0.0)
        self.t_s += dt_s
        slide = self.speed_mps - self.wheel_speed_mps
        return RigState(
            t_s=self.t_s,
            dt_s=dt_s,
            wheel_speed_mps=self.wheel_speed_mps,
            roller_speed_mps=self.speed_mps,
            wheel_accel_mps2=(self.wheel_speed_mps - v_w0) / dt_s,
            roller_accel_mps2=0.0,
            creepage=slide / self.speed_mps,
            slide_velocity_mps=slide,
            brake_force_n=torque / CTX.braking_radius_m,
            brake_torque_nm=torque,
            pressure_bar=self.pressure_bar,
            pressure_cmd_bar=cmd_bar,
            adhesion_force_n=self.force_n(slide),
            distance_m=self.speed_mps * self.t_s,
            valid=True,
        )


@dataclass
class Trace:
    force_n: list[float] = field(default_factory=list)
    cmd_bar: list[float] = field(default_factory=list)
    slide_mps: list[float] = field(default_factory=list)
    wheel_mps: list[float] = field(default_factory=list)


def run_closed_loop(
    ctrl: AntiskidController,
    plant: ToyPlant,
    duration_s: float,
    demand_bar: float,
    ctx: ControllerContext = CTX,
    mu0_at: Callable[[float], float] | None = None,
) -> Trace:
    """Close the loop for ``duration_s``; ``mu0_at(t)`` (if given) changes the toy's μ0 over time."""
    ctrl.reset(ctx)
    trace = Trace()
    state = plant.step(0.0)
    for _ in range(round(duration_s / 1e-3)):
        if mu0_at is not None:
            plant.mu0 = mu0_at(plant.t_s)
        out = ctrl.update(state, demand_bar)
        state = plant.step(out.pressure_cmd_bar)
        trace.force_n.append(state.adhesion_force_n)
        trace.cmd_bar.append(out.pressure_cmd_bar)
        trace.slide_mps.append(state.slide_velocity_mps)
        trace.wheel_mps.append(state.wheel_speed_mps)
    return trace
