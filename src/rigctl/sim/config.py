"""Realism section (``sim:``) of the rig config: how much the simulated plant's nodes differ from the truth.

Every imperfection a real node has is here, on by default at a plausible value, so that controllers are
developed against noisy, quantised, lagging, jittery data and not against the model's exact state. Set a
value to 0 (or ``false``) to switch that imperfection off. ``docs/sim.md`` gives the reasoning for each
default.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from rigctl.base.yamlio import StrictModel


class EncoderRealism(StrictModel):
    """Incremental encoder nodes (wheelset and roller).

    Quantisation is the contract's: whole counts at the DBC's ``EncCountsPerRev`` latched on a µs node clock
    (a real node cannot send fractions). What is configurable is what a real sin/cos interpolator adds.
    """

    interpolation_noise_counts: float = Field(0.3, ge=0.0, le=100.0)
    """Standard deviation of the interpolated position error, counts (white; 0 = ideal interpolator)."""
    clock_offset: bool = True
    """Each node's µs clock starts at its own (seeded) random phase, as unsynchronised nodes do."""


class ForceBeamRealism(StrictModel):
    """Strain-gauge beam and its amplifier."""

    noise_n: float = Field(2.0, ge=0.0, le=500.0)
    """Standard deviation of the white measurement noise on the brake force, N."""
    offset_n: float = Field(4.0, ge=-500.0, le=500.0)
    """Zero offset of the amplifier (what the tare at zero pressure removes), N."""
    span_error: float = Field(0.0, ge=-0.2, le=0.2)
    """Relative error of the amplifier's span against the calibration file (0.01 = reads 1 % high)."""
    bandwidth_hz: float = Field(200.0, ge=0.0, le=10_000.0)
    """First-order low-pass of the amplifier; 0 = no filter."""


class ValveRealism(StrictModel):
    """Proportional pressure valve. Lag and dead time default to the plant's (``plant:``) valve values."""

    time_constant_s: float | None = Field(None, gt=0.0, le=2.0)
    """Override of the valve's first-order lag; ``null`` = the plant's value."""
    dead_time_s: float | None = Field(None, ge=0.0, le=0.5)
    """Override of the valve's dead time; ``null`` = the plant's value."""
    pressure_noise_bar: float = Field(0.01, ge=0.0, le=1.0)
    """Standard deviation of the valve's own pressure-sensor noise, bar."""
    tracking_error_bar: float = Field(1.0, gt=0.0, le=8.0)
    tracking_timeout_s: float = Field(0.5, gt=0.0, le=10.0)
    """The valve controller sets ``FaultTracking`` when the pressure stays further than ``tracking_error_bar``
    from its set-point for longer than ``tracking_timeout_s`` (a stuck or slow valve)."""
    exhaust_time_constant_s: float | None = Field(None, gt=0.0, le=1.0)
    """Override of the e-stop chain's exhaust valve time constant (while the chain is latched the caliper vents
    to atmosphere with it, whatever the proportional valve does); ``null`` = the model's
    (``rigctl.model.valve.EXHAUST_TIME_CONSTANT_S``, 0.02 s)."""
    failsafe: Literal["vent", "hold"] = "vent"
    """What the valve does when RIGCTL's heartbeat is lost: ``vent`` (a proportional regulator with no
    set-point outputs 0, the brake releases) or ``hold`` (keep the last set-point)."""


class DriveRealism(StrictModel):
    """Motor drive on the left roller: a PI speed loop with a torque limit and a current-loop lag."""

    torque_limit_nm: float = Field(120.0, gt=0.0, le=2000.0)
    """Largest torque the drive puts on the roller shaft, N·m: sets the spin-up time."""
    speed_kp_nms: float = Field(40.0, ge=0.0, le=1.0e4)
    """Proportional gain of the speed loop, N·m per (rad/s) of roller speed error."""
    speed_ki_nm: float = Field(80.0, ge=0.0, le=1.0e5)
    """Integral gain of the speed loop, N·m per rad of accumulated roller angle error."""
    torque_time_constant_s: float = Field(0.005, ge=0.0, le=1.0)
    """Current-loop lag of the applied torque; 0 = instantaneous."""
    ramp_mps2: float = Field(3.0, gt=0.0, le=100.0)
    """Set-point ramp of the drive (surface speed per second), as drives ramp their reference."""
    inertia_feedforward: bool = False
    """The drive feeds its reference ramp's acceleration × the load inertia (roller, flywheel, drive train and
    the wheelset through the contact) forward as torque, as servo drives do once commissioning has measured
    the inertia: the PI loop then holds only the load torque, and follows the ramp without the plain PI's lag
    (spin-up to 100 km/h 0.7 s sooner). Off by default: the anti-skid bench's figures were measured with the
    plain PI loop, and the ``default`` controller's patch cell (100 km/h, 16 t) brakes 20 % longer after the
    tighter spin-up (stop distance 1.29 × the ideal instead of 1.08 — on every seed: a state the controller
    starts from, not noise), which is the controller's to explain. The plain loop's defect this would also
    cure — its integral carries the ramp's torque past the ramp's end, which after a stop drove the roller
    backwards to −0.2 m/s — is handled by the stop itself (OFF1, ``nodes/drive.py``)."""


class TimingRealism(StrictModel):
    """Frame timing. Jitter applies on the wall clock only: lockstep stays deterministic."""

    jitter_s: float = Field(50e-6, ge=0.0, le=1e-3)
    """Standard deviation of each frame's send time around its schedule, realtime only."""
    heartbeat_timeout_s: float = Field(0.25, gt=0.0, le=5.0)
    """A node declares RIGCTL lost when its heartbeat has not been seen for this long (and before the first)."""


class SimConfig(StrictModel):
    """Realism of the simulated plant (``sim:`` in ``configs/rig.yaml``)."""

    seed: int = Field(0, ge=0, le=2**63 - 1)
    """Seed of every random draw (noise, jitter); the same seed and inputs give byte-identical frames."""
    frame_s: float = Field(
        1e-3,
        ge=1e-4,
        le=0.01,
        description="model frame; ≥ 0.1 ms: each frame costs ~40 µs of CPU, so a 1 ns frame would take a "
        "day per simulated second (it must also divide every DBC cycle time)",
    )
    """Model step of the plant, s (every DBC cycle time must be a multiple of it)."""
    encoder: EncoderRealism = Field(default_factory=EncoderRealism)
    force_beam: ForceBeamRealism = Field(default_factory=ForceBeamRealism)
    valve: ValveRealism = Field(default_factory=ValveRealism)
    drive: DriveRealism = Field(default_factory=DriveRealism)
    timing: TimingRealism = Field(default_factory=TimingRealism)
