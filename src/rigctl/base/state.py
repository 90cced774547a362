"""The estimator's output: what every controller sees. SI units; no bus, no raw counts."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(slots=True)
class RigState:
    """The rig's state as estimated this cycle from the drivers' readings. Read-only by convention (not
    ``frozen``: a frozen dataclass of 15 fields costs 1.5 µs more to build, every cycle).

    ``creepage`` follows the paper's braking convention: (v_roller − v_wheel) / v_roller, positive when the
    wheel turns slower than the roller (braking), 0 when either speed is below the estimator's floor.
    ``adhesion_force_n`` is the total wheel–roller longitudinal force on the wheelset (both wheels) estimated
    from the measured brake force and the wheel acceleration: F ≈ (T_brake − J_w·dω/dt) / r.
    """

    t_s: float
    dt_s: float
    """Measured time since the previous cycle (never assumed)."""
    wheel_speed_mps: float
    roller_speed_mps: float
    wheel_accel_mps2: float
    roller_accel_mps2: float
    creepage: float
    slide_velocity_mps: float
    brake_force_n: float
    brake_torque_nm: float
    pressure_bar: float
    pressure_cmd_bar: float
    """The command sent last cycle (after interlocks)."""
    adhesion_force_n: float
    distance_m: float
    """Roller distance since brake application (0 before)."""
    valid: bool
    """False when any input the estimate depends on is stale or implausible this cycle."""
