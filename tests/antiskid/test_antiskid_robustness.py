"""Every built-in controller survives any finite input sequence: no exception, a finite command.

A controller that raises puts the rig into the safe state with a software trip, mid-brake; the loop survives
it (control/loop.py), but the test it ruins is the rig's. A pair fuzz of rig configs found one on the full
stack: ``adhesion``'s σ back-off divided by ``sigma_top`` with that feature off (0) as soon as the filtered σ
went negative, which noisy signals do on any rig. Here hypothesis drives each controller with sequences that
look like brakes (falling speeds, creepage excursions, slides, noise, spikes, invalid cycles, jittered dt)
over a wide range of rig constants, and checks the only contract that holds for every input: the command is a
finite number and ``update`` returns.
"""

from __future__ import annotations

import math
from datetime import timedelta

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rigctl.antiskid import controller_names, get_controller
from rigctl.antiskid.base import ControllerContext
from rigctl.base.state import RigState

CONTROLLERS = controller_names()

contexts = st.builds(
    ControllerContext,
    wheel_radius_m=st.floats(0.05, 1.0),
    wheel_inertia_kgm2=st.floats(1e-4, 10.0),
    braking_radius_m=st.floats(0.02, 0.5),
    pad_mu=st.floats(0.05, 1.0),
    mass_kg=st.floats(10.0, 50_000.0),
    valve_time_constant_s=st.sampled_from([0.0, 0.005, 0.05, 0.2, 2.0]),
    valve_dead_time_s=st.sampled_from([0.0, 0.002, 0.01, 0.1]),
    rate_hz=st.sampled_from([200.0, 1000.0, 5000.0]),
    brake_torque_per_bar_nm=st.floats(0.01, 100.0),
    creep_stiffness_n=st.floats(0.0, 1e8),
    normal_force_n=st.floats(0.0, 1e6),
)


def brake_like(seed: int, n: int, ctx: ControllerContext) -> list[tuple[RigState, float]]:
    """A random brake: speed falling from v0, creepage wandering (slides to 1), noise, spikes, invalid
    cycles, dt jitter and a demand that steps and ramps."""
    rng = np.random.default_rng(seed)
    v = float(rng.uniform(0.0, 45.0))
    dt_nominal = 1.0 / ctx.rate_hz
    creep = 0.0
    demand = float(rng.uniform(0.0, 8.0))
    noise = float(rng.choice([0.0, 0.01, 0.3]))
    out: list[tuple[RigState, float]] = []
    t = 0.0
    v_wheel_prev = v
    for _ in range(n):
        dt = dt_nominal * float(rng.choice([1.0, 1.0, 1.0, 0.5, 3.0]))
        t += dt
        v = max(0.0, v - float(rng.uniform(0.0, 4.0)) * dt)
        creep = float(np.clip(creep + rng.normal(0.0, 0.02), -0.3, 1.0))
        if rng.random() < 0.01:
            creep = float(rng.choice([0.0, 1.0, -0.2]))
        v_wheel = max(0.0, v * (1.0 - creep) + float(rng.normal(0.0, noise)))
        if rng.random() < 0.005:  # a spike the estimator let through
            v_wheel = float(rng.uniform(0.0, 60.0))
        if rng.random() < 0.02:
            demand = float(rng.choice([0.0, 1.0, 4.0, 8.0, rng.uniform(0.0, 8.0)]))
        p = float(np.clip(demand + rng.normal(0.0, 0.1), 0.0, 8.5))
        force = p * ctx.brake_torque_per_bar_nm / ctx.braking_radius_m + rng.normal(0.0, 5.0)
        accel = (v_wheel - v_wheel_prev) / dt
        v_wheel_prev = v_wheel
        cr = (v - v_wheel) / v if v > 0.1 and v_wheel > 0.0 else 0.0
        state = RigState(
            t_s=t,
            dt_s=dt,
            wheel_speed_mps=v_wheel,
            roller_speed_mps=v,
            wheel_accel_mps2=accel,
            roller_accel_mps2=float(rng.normal(-2.0, 1.0)),
            creepage=cr,
            slide_velocity_mps=v - v_wheel,
            brake_force_n=float(force),
            brake_torque_nm=p * ctx.brake_torque_per_bar_nm,
            pressure_bar=p,
            pressure_cmd_bar=demand,
            adhesion_force_n=float(rng.normal(1000.0, 800.0)),
            distance_m=t * v,
            valid=bool(rng.random() > 0.01),
        )
        out.append((state, demand))
    return out


@pytest.mark.parametrize("name", CONTROLLERS)
def test_controller_never_raises_and_commands_a_finite_pressure(name: str) -> None:
    @settings(
        max_examples=25,
        derandomize=True,
        database=None,
        deadline=timedelta(seconds=5),
        suppress_health_check=[HealthCheck.too_slow],
    )
    @given(ctx=contexts, seed=st.integers(0, 2**32 - 1))
    def check(ctx: ControllerContext, seed: int) -> None:
        controller = get_controller(name)
        controller.reset(ctx)
        for i, (state, demand) in enumerate(brake_like(seed, 1000, ctx)):
            out = controller.update(state, demand)
            assert math.isfinite(out.pressure_cmd_bar), (i, state, demand, out)

    check()
