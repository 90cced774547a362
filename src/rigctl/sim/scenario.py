"""Scenario files (``sim/scenarios/*.yaml``): the rail condition and the faults of one simulated run.

A scenario is what the world does to the rig, independent of the rig's configuration and of the manoeuvre:
which friction law holds at the wheel–roller contact, how its μ0 changes along the roller distance since brake
application (a wet patch, a sudden drop), and which faults strike when. ``docs/sim.md`` documents the schema.
"""

from __future__ import annotations

import bisect
import heapq
import math
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field, PrivateAttr, field_validator, model_validator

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
MAX_DISTANCE_M = 1.0e5
"""Roller distances of adhesion changes and profiles within 100 km (rig scale; no stop is near it)."""
MAX_ADHESION_CHANGES = 100_000
"""Most adhesion changes a scenario may expand to (a 0.001 m staircase over 100 m; the plant looks them up
in a sorted table, but a profile that would expand to millions is a typo, not a rail)."""
MAX_AMPLITUDE = 1.0e9
"""Largest noise or spike amplitude in the target's units (far beyond every signal's range: it saturates)."""

_NEEDS_TARGET = {"sensor_dropout", "frozen_value", "noise_burst", "spike", "counter_reset"}
_NO_TARGET = {"stuck_valve", "slow_valve", "unknown_id_flood", "estop", "rogue_estop_clear"}
ROGUE_COMMAND_TARGETS: tuple[str, ...] = ("valve", "drive")
"""``rogue_command``: another sender on rigctl's VALVE_CMD or DRIVE_CMD."""


class AdhesionChange(StrictModel):
    """μ0 is ``mu0`` on ``[from_m, to_m)`` of roller distance since brake application (``to_m: null`` = to
    the end of the run). Outside every change the scenario's own ``mu0`` holds."""

    from_m: float = Field(ge=0.0, le=MAX_DISTANCE_M)
    to_m: float | None = Field(None, gt=0.0, le=MAX_DISTANCE_M)
    mu0: float = Field(gt=0.0, le=1.0)

    @model_validator(mode="after")
    def _ordered(self) -> AdhesionChange:
        if self.to_m is not None and self.to_m <= self.from_m:
            raise ValueError(f"to_m ({self.to_m}) must be greater than from_m ({self.from_m})")
        return self


class Profile(StrictModel):
    """A generated adhesion profile on [from_m, to_m) of roller distance (rig scale), expanded into steps.

    * ``ramp``: μ0 from ``mu0_from`` to ``mu0_to`` linearly, as a staircase of ``step_m`` (slowly varying rail);
    * ``random``: segments of seeded random length in [``segment_min_m``, ``segment_max_m``], μ0 of each drawn
      log-uniformly in [``mu0_min``, ``mu0_max``] (randomly fluctuating rail);
    * ``repeat``: patches of μ0 ``mu0``, ``length_m`` long, every ``period_m`` (repeated patches).
    """

    kind: Literal["ramp", "random", "repeat"]
    from_m: float = Field(ge=0.0, le=MAX_DISTANCE_M)
    to_m: float = Field(gt=0.0, le=MAX_DISTANCE_M)
    mu0_from: float | None = Field(None, gt=0.0, le=1.0)
    mu0_to: float | None = Field(None, gt=0.0, le=1.0)
    step_m: float = Field(0.5, gt=0.0)
    mu0_min: float | None = Field(None, gt=0.0, le=1.0)
    mu0_max: float | None = Field(None, gt=0.0, le=1.0)
    segment_min_m: float = Field(1.0, gt=0.0)
    segment_max_m: float = Field(5.0, gt=0.0)
    seed: int = Field(0, ge=0)
    mu0: float | None = Field(None, gt=0.0, le=1.0)
    length_m: float = Field(1.0, gt=0.0)
    period_m: float = Field(5.0, gt=0.0)

    @model_validator(mode="after")
    def _complete(self) -> Profile:
        if self.to_m <= self.from_m:
            raise ValueError(f"to_m ({self.to_m}) must be greater than from_m ({self.from_m})")
        need = {
            "ramp": ("mu0_from", "mu0_to"),
            "random": ("mu0_min", "mu0_max"),
            "repeat": ("mu0",),
        }[self.kind]
        missing = [n for n in need if getattr(self, n) is None]
        if missing:
            raise ValueError(f"profile kind {self.kind} needs {', '.join(missing)}")
        if self.kind == "random" and (self.mu0_max or 0) < (self.mu0_min or 0):
            raise ValueError("mu0_max must be at least mu0_min")
        if self.kind == "random" and self.segment_max_m < self.segment_min_m:
            raise ValueError("segment_max_m must be at least segment_min_m")
        if self.kind == "repeat" and self.length_m >= self.period_m:
            raise ValueError("length_m must be shorter than period_m")
        if self.max_steps() > MAX_ADHESION_CHANGES:
            raise ValueError(
                f"expands to up to {self.max_steps():.0f} adhesion changes, more than {MAX_ADHESION_CHANGES}"
                f" (a longer {self._pitch_field()} or a shorter from_m..to_m)"
            )
        return self

    def _pitch_field(self) -> str:
        return {"ramp": "step_m", "random": "segment_min_m", "repeat": "period_m"}[self.kind]

    def max_steps(self) -> float:
        """How many changes :meth:`steps` makes at most: checked before expanding, so that a typo (``step_m:
        1e-9``) is an error naming the field, not a hang."""
        return math.ceil((self.to_m - self.from_m) / getattr(self, self._pitch_field()))

    def steps(self) -> list[AdhesionChange]:
        """The profile as piecewise-constant adhesion changes (deterministic)."""
        out: list[AdhesionChange] = []
        if self.kind == "ramp":
            assert self.mu0_from is not None and self.mu0_to is not None
            n = max(1, math.ceil((self.to_m - self.from_m) / self.step_m - 1e-9))
            for i in range(n):
                a = self.from_m + i * self.step_m
                b = min(self.to_m, a + self.step_m)
                frac = (i + 0.5) / n
                mu = self.mu0_from + frac * (self.mu0_to - self.mu0_from)
                out.append(AdhesionChange(from_m=round(a, 4), to_m=round(b, 4), mu0=round(mu, 5)))
        elif self.kind == "random":
            assert self.mu0_min is not None and self.mu0_max is not None
            rng = np.random.default_rng(self.seed)
            a = self.from_m
            lo, hi = math.log(self.mu0_min), math.log(self.mu0_max)
            while a < self.to_m - 1e-9:
                b = min(self.to_m, a + float(rng.uniform(self.segment_min_m, self.segment_max_m)))
                mu = math.exp(float(rng.uniform(lo, hi)))
                out.append(AdhesionChange(from_m=round(a, 4), to_m=round(b, 4), mu0=round(mu, 5)))
                a = b
        else:
            assert self.mu0 is not None
            a = self.from_m
            while a < self.to_m - 1e-9:
                b = min(self.to_m, a + self.length_m)
                out.append(AdhesionChange(from_m=round(a, 4), to_m=round(b, 4), mu0=self.mu0))
                a += self.period_m
        return out


def with_profiles(changes: list[AdhesionChange], profiles: list[Profile]) -> list[AdhesionChange]:
    """``changes``, then each profile's steps in order (a later one wins where they overlap): a scenario's
    ``profiles:`` and a programme cell's are laid on the same way."""
    return [*changes, *(step for prof in profiles for step in prof.steps())]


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
    profiles: list[Profile] = Field(default_factory=list)
    """Generated adhesion profiles (ramp, random, repeat), expanded at load into ``adhesion`` after its own
    entries, in this order, and then emptied: the scenario the plant runs (and the log's ``config`` records)
    holds only the concrete steps, so a dumped scenario loads back to the same one."""
    faults: list[Fault] = Field(default_factory=list)
    description: str = ""
    _mu0_table: tuple[list[AdhesionChange], float, list[float], list[float]] | None = PrivateAttr(None)
    """(the changes and μ0 it was resolved from, boundaries, μ0 per interval): see :meth:`mu0_at`."""

    @model_validator(mode="after")
    def _expand_profiles(self) -> Scenario:
        if self.profiles:
            bound = len(self.adhesion) + sum(prof.max_steps() for prof in self.profiles)
            if bound > MAX_ADHESION_CHANGES:
                raise ValueError(
                    f"profiles expand to up to {bound:.0f} adhesion changes; at most {MAX_ADHESION_CHANGES} in"
                    " all (longer steps, segments or periods)"
                )
            # frozen model: the expansion is part of validation, so it writes the fields once, here
            object.__setattr__(self, "adhesion", with_profiles(self.adhesion, self.profiles))
            object.__setattr__(self, "profiles", [])
        # resolved here, not on first use: a scenario's equality (which counts private attributes) must not
        # depend on whether it has been asked for μ0 yet
        self._mu0_table = (self.adhesion, self.mu0, *_resolve_changes(self.mu0, self.adhesion))
        return self

    @field_validator("friction_law")
    @classmethod
    def _known_law(cls, name: str) -> str:
        key = name.strip().lower()
        if key not in law_names():
            raise ValueError(f"unknown friction law (valid: {', '.join(law_names())})")
        return key

    def mu0_at(self, distance_m: float | None) -> float:
        """μ0 at a roller distance since brake application (``None`` = the brake is not applied yet).

        Where changes overlap, the last one in file order that covers the distance wins. The simulated plant
        asks every frame, so the changes are resolved once into a sorted table of boundaries (bisected):
        a random profile of thousands of segments costs what a single patch does.
        """
        if distance_m is None or not self.adhesion or math.isnan(distance_m):  # NaN: no change covers it
            return self.mu0
        table = self._mu0_table
        if table is None or table[0] is not self.adhesion or table[1] != self.mu0:  # a model_copy(update=)
            table = self._mu0_table = (self.adhesion, self.mu0, *_resolve_changes(self.mu0, self.adhesion))
        return table[3][bisect.bisect_right(table[2], distance_m)]


def _resolve_changes(mu0: float, changes: list[AdhesionChange]) -> tuple[list[float], list[float]]:
    """Boundaries b_0 < … < b_n of every change and μ0 on each interval: ``values[0]`` below b_0 (no change
    starts there), ``values[i]`` on [b_(i-1), b_i). Swept once with a heap of the changes covering the current
    interval, the highest index (last in file order) on top; ended ones are dropped as they surface."""
    starts: dict[float, list[int]] = {}
    for i, c in enumerate(changes):
        starts.setdefault(c.from_m, []).append(i)
    bounds = sorted({c.from_m for c in changes} | {c.to_m for c in changes if c.to_m is not None})
    values = [mu0]
    active: list[int] = []  # heap of -index
    for b in bounds:
        for i in starts.get(b, ()):
            heapq.heappush(active, -i)
        while active:
            top = changes[-active[0]]
            if top.to_m is not None and top.to_m <= b:
                heapq.heappop(active)
            else:
                break
        values.append(changes[-active[0]].mu0 if active else mu0)
    return bounds, values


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
