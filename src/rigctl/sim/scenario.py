"""Scenario files (``sim/scenarios/*.yaml``): the rail condition and the faults of one simulated run.

A scenario is what the world does to the rig, independent of the rig's configuration and of the manoeuvre:
which friction law holds at the wheel–roller contact, how its μ0 changes along the roller distance since brake
application (a wet patch, a sudden drop), and which faults strike when. ``docs/sim.md`` documents the schema.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator

from rigctl.base.paths import sim_dir
from rigctl.base.yamlio import StrictModel, load_yaml
from rigctl.can.limits import VALVE_MAX_BAR
from rigctl.model.friction import law_names

FaultKind = Literal[
    "sensor_dropout",
    "frozen_value",
    "noise_burst",
    "spike",
    "counter_reset",
    "stuck_valve",
    "slow_valve",
    "unknown_id_flood",
    "estop",
    "rogue_command",
    "rogue_estop_clear",
]
NodeTarget = Literal["wheel_encoder", "roller_encoder", "force_beam", "valve", "drive", "safety"]
RigctlPhase = Literal["spinup", "settle", "coast", "brake", "release"]
"""rigctl's manoeuvre phases a ``time_base: phase`` fault can be anchored to (as the plant sees them on the bus)."""
PHASES: tuple[str, ...] = ("spinup", "settle", "coast", "brake", "release")

SENSOR_TARGETS: tuple[str, ...] = ("wheel_encoder", "roller_encoder", "force_beam", "valve", "drive")
"""Nodes with a measured main signal: targets of every node-level fault (dropout, frozen value, noise, spike,
reboot)."""
NODE_TARGETS: tuple[str, ...] = (*SENSOR_TARGETS, "safety")
"""The safety node may also drop out, freeze or reboot (it has no main signal for noise or spikes)."""

MAX_FAULT_TIME_S = 3600.0
"""Fault times and durations within an hour (longer than any manoeuvre's phases together)."""
MAX_AMPLITUDE = 1.0e9
"""Largest noise or spike amplitude in the target's units (far beyond every signal's range: it saturates)."""

_NEEDS_TARGET = {"sensor_dropout", "frozen_value", "noise_burst", "spike", "counter_reset"}
_NO_TARGET = {"stuck_valve", "slow_valve", "unknown_id_flood", "estop", "rogue_estop_clear"}
ROGUE_COMMAND_TARGETS: tuple[str, ...] = ("valve", "drive")
"""``rogue_command``: another sender on rigctl's VALVE_CMD or DRIVE_CMD."""


class AdhesionChange(StrictModel):
    """μ0 is ``mu0`` on ``[from_m, to_m)`` of roller distance since brake application (``to_m: null`` = to
    the end of the run). Outside every change the scenario's own ``mu0`` holds."""

    from_m: float = Field(ge=0.0, le=1.0e5)
    to_m: float | None = Field(None, gt=0.0, le=1.0e5)
    mu0: float = Field(gt=0.0, le=1.0)

    @model_validator(mode="after")
    def _ordered(self) -> AdhesionChange:
        if self.to_m is not None and self.to_m <= self.from_m:
            raise ValueError(f"to_m ({self.to_m}) must be greater than from_m ({self.from_m})")
        return self


class Fault(StrictModel):
    """One fault. ``at_s`` counts from brake application (the first non-vent valve command the valve node
    receives) unless ``time_base: run``, then from the start of the run (simulated or wall time 0), or
    ``time_base: phase``, then from the moment the plant sees rigctl enter ``phase`` (its heartbeat's
    ``State``; coast is ``SETTLE`` with the drive commanded torque off). ``duration_s: null`` = until the end
    of the run."""

    at_s: float = Field(ge=0.0, le=MAX_FAULT_TIME_S)
    kind: FaultKind
    target: NodeTarget | None = None
    duration_s: float | None = Field(None, gt=0.0, le=MAX_FAULT_TIME_S)
    time_base: Literal["brake", "run", "phase"] = "brake"
    phase: RigctlPhase | None = None
    """``time_base: phase`` only (and required there): the rigctl phase whose entry ``at_s`` counts from."""
    amplitude: float | None = Field(None, ge=-MAX_AMPLITUDE, le=MAX_AMPLITUDE)
    """noise_burst: standard deviation; spike: offset added to one frame. Units of the target's main signal
    (counts for encoders, N for the force beam, bar for the valve, m/s for the drive). Default per target."""
    value_bar: float | None = Field(None, ge=0.0, le=VALVE_MAX_BAR)
    """stuck_valve: the pressure it sticks at; ``null`` = the caliper pressure at the instant it sticks.
    rogue_command on the valve: the set-point the rogue sends (``null`` = the valve's maximum)."""
    factor: float = Field(10.0, gt=1.0, le=1000.0)
    """slow_valve: the valve's time constant and dead time are multiplied by this."""
    rate_hz: float = Field(2000.0, gt=0.0, le=20_000.0)
    """unknown_id_flood: frames per second of IDs the DBC does not define."""
    can_id: int | None = Field(None, ge=0, le=0x7FF)
    """unknown_id_flood: the ID to flood with; ``null`` = cycle through a few IDs unused by the DBC."""

    @model_validator(mode="after")
    def _target_fits_kind(self) -> Fault:
        if self.kind in _NEEDS_TARGET:
            valid = SENSOR_TARGETS if self.kind in ("noise_burst", "spike") else NODE_TARGETS
            if self.target is None or self.target not in valid:
                raise ValueError(f"kind {self.kind} needs target, one of {', '.join(valid)}")
        elif self.kind == "rogue_command" and self.target not in ROGUE_COMMAND_TARGETS:
            raise ValueError(f"kind rogue_command needs target, one of {', '.join(ROGUE_COMMAND_TARGETS)}")
        elif self.kind in _NO_TARGET and self.target is not None:
            raise ValueError(f"kind {self.kind} takes no target (got {self.target})")
        if self.amplitude is not None:
            if self.kind not in ("noise_burst", "spike"):
                raise ValueError(f"amplitude is for noise_burst and spike, not {self.kind}")
            if self.kind == "noise_burst" and self.amplitude <= 0.0:
                raise ValueError(
                    f"amplitude of a noise_burst is a standard deviation: must be > 0 (got {self.amplitude})"
                )
            if self.kind == "spike" and self.amplitude == 0.0:
                raise ValueError("amplitude of a spike must not be 0 (a spike of 0 is no fault)")
        if self.value_bar is not None and not (
            self.kind == "stuck_valve" or (self.kind == "rogue_command" and self.target == "valve")
        ):
            raise ValueError(
                f"value_bar is for stuck_valve and a rogue_command on the valve, not {self.kind}"
            )
        return self

    @model_validator(mode="after")
    def _phase_fits_time_base(self) -> Fault:
        if self.time_base == "phase" and self.phase is None:
            raise ValueError(f"time_base phase needs phase, one of {', '.join(PHASES)}")
        if self.time_base != "phase" and self.phase is not None:
            raise ValueError(f"phase is only valid with time_base: phase (got time_base: {self.time_base})")
        return self


class Scenario(StrictModel):
    """The rail condition and faults of one run (``sim/scenarios/*.yaml``)."""

    friction_law: str = "fingberg"
    """constant | kraft | fingberg | periard | galton (or a printed variant the model keeps: ``rigctl.model.friction.law_names()``)."""
    mu0: float = Field(0.4, gt=0.0, le=1.0)
    velocity_scale_mps: float | None = Field(None, gt=0.0, le=100.0)
    """Velocity scale of the friction law (``null`` = the model's documented default)."""
    adhesion: list[AdhesionChange] = Field(default_factory=list)
    faults: list[Fault] = Field(default_factory=list)
    description: str = ""

    @field_validator("friction_law")
    @classmethod
    def _known_law(cls, name: str) -> str:
        key = name.strip().lower()
        if key not in law_names():
            raise ValueError(f"unknown friction law (valid: {', '.join(law_names())})")
        return key

    def mu0_at(self, distance_m: float | None) -> float:
        """μ0 at a roller distance since brake application (``None`` = the brake is not applied yet).

        Changes are looked up in file order; the last one covering the distance wins.
        """
        mu0 = self.mu0
        if distance_m is None:
            return mu0
        for change in self.adhesion:
            if distance_m >= change.from_m and (change.to_m is None or distance_m < change.to_m):
                mu0 = change.mu0
        return mu0


def scenarios_dir() -> Path:
    return sim_dir() / "scenarios"


def default_scenario_path() -> Path:
    return scenarios_dir() / "dry.yaml"


def load_scenario(path: str | Path | None = None) -> Scenario:
    """Load and validate a scenario file (default: dry rail). A bare name resolves in ``sim/scenarios/``."""
    if path is None:
        return load_yaml(Scenario, default_scenario_path())
    p = Path(path)
    if not p.exists() and p.parent == Path("."):
        candidate = scenarios_dir() / (p.name if p.suffix else f"{p.name}.yaml")
        if candidate.exists():
            p = candidate
    return load_yaml(Scenario, p)
