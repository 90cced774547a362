"""The EN 15595-style test programme: bench cells as data (``sim/scenarios/programme/*.yaml``).

Why a programme beside the μ0 × V0 × load matrix: the matrix holds adhesion constant or changes it once, while
contaminated rail changes it the way EN 15595's WSP test programme imitates — very and extremely low
adhesion, drops at several points of the stop, recovery (full and partial), many patches per stop, short
patches, slowly varying and randomly fluctuating adhesion — and a controller must hold its figures with a
noisier sensor set, a faster or slower valve and a faster demand ramp. Each programme file lists cells; each
cell is a manoeuvre (full-scale V0 and axle load, the demand ramp), a scenario in the schema of
``sim/scenarios/*.yaml`` (friction law, μ0, adhesion changes along the roller distance since brake
application, at rig scale), optional generated adhesion profiles, and realism variants of the simulated
plant. Generated profiles are expanded here, deterministically (seeded), into the scenario's piecewise-
constant adhesion changes, so the plant, the harness and the oracle all see one list of steps.

Schema of one file::

    description: text
    cells:
      - name: patch-short 100km/h 16t      # unique over the programme
        kind: short_patch                  # one of KINDS
        v0_kmh: 100
        axle_load_t: 16
        ramp_s: 1.0                        # demand 8 bar reached in this time (0.3 s = a fast ramp)
        quick: false                       # part of ``--quick``
        seed: 0                            # plant noise seed
        scenario: {friction_law: fingberg, mu0: 0.4, adhesion: [{from_m: 8, to_m: 9, mu0: 0.05}]}
        profiles:                          # optional, appended to scenario.adhesion in this order
          - {kind: ramp, from_m: 0, to_m: 30, mu0_from: 0.4, mu0_to: 0.07, step_m: 0.5}
          - {kind: random, from_m: 0, to_m: 80, mu0_min: 0.05, mu0_max: 0.3, segment_min_m: 1,
             segment_max_m: 5, seed: 1}
          - {kind: repeat, from_m: 3, to_m: 30, mu0: 0.07, length_m: 2, period_m: 5}
        realism: {valve_lag_factor: 2, valve_dead_time_factor: 2, noise_factor: 1}
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal, get_args

from pydantic import Field

from rigctl.base.errors import ConfigError
from rigctl.base.paths import sim_dir
from rigctl.base.yamlio import StrictModel, load_yaml
from rigctl.campaign.harness import AdhesionStep
from rigctl.control.manoeuvre import MAX_AXLE_LOAD_T, MAX_SPEED_KMH
from rigctl.sim.scenario import AdhesionChange, Profile, Scenario, with_profiles

Kind = Literal[
    "very_low",
    "extremely_low",
    "drop",
    "recovery",
    "partial_recovery",
    "repeated_patches",
    "short_patch",
    "slow_varying",
    "random",
    "sensor_noise",
    "valve_variant",
    "fast_ramp",
]
KINDS: tuple[str, ...] = get_args(Kind)
"""The programme's kinds of cell (EN 15595's test conditions, in the rig's terms)."""


class Realism(StrictModel):
    """Variants of the simulated plant for one cell (factors on the rig config's values; 1 = as configured).

    The controller is not told: it keeps the rig config's nominal valve in its context, as on a rig whose
    valve has aged or been replaced.
    """

    valve_lag_factor: float = Field(1.0, ge=0.1, le=10.0)
    valve_dead_time_factor: float = Field(1.0, ge=0.1, le=10.0)
    noise_factor: float = Field(1.0, ge=0.0, le=20.0)
    """Multiplies the encoders' interpolation noise, the force beam's noise and the pressure sensor's noise."""


class ProgrammeCell(StrictModel):
    name: str = Field(min_length=1)
    kind: Kind
    v0_kmh: float = Field(gt=0.0, le=MAX_SPEED_KMH)
    axle_load_t: float = Field(gt=0.0, le=MAX_AXLE_LOAD_T)
    ramp_s: float = Field(1.0, ge=0.0, le=10.0)
    quick: bool = False
    seed: int = Field(0, ge=0)
    scenario: Scenario = Field(default_factory=Scenario)
    profiles: list[Profile] = Field(default_factory=list)
    realism: Realism = Field(default_factory=Realism)
    description: str = ""

    def adhesion(self) -> list[AdhesionChange]:
        """The scenario's changes, then each profile's steps (later ones win where they overlap)."""
        return with_profiles(self.scenario.adhesion, self.profiles)


class ProgrammeFile(StrictModel):
    description: str = ""
    cells: list[ProgrammeCell] = Field(min_length=1)


def programme_dir() -> Path:
    return sim_dir() / "scenarios" / "programme"


def load_programme(directory: Path | None = None) -> list[ProgrammeCell]:
    """Every cell of every ``*.yaml`` in ``directory`` (default ``sim/scenarios/programme``), file by file in
    name order, or of one programme file. Invalid files raise ConfigError naming the file and field; duplicate
    cell names too, and a path with no programme file in it (a bench of nothing is a mistake, not a pass)."""
    d = directory or programme_dir()
    if d.is_file():
        files = [d]
    elif d.is_dir():
        files = sorted(d.glob("*.yaml"))
    else:
        raise ConfigError(f"{d}: no such programme file or folder")
    if not files:
        raise ConfigError(f"{d}: no programme file (*.yaml) in this folder")
    cells: list[ProgrammeCell] = []
    seen: dict[str, Path] = {}
    for path in files:
        prog = load_yaml(ProgrammeFile, path)
        for c in prog.cells:
            if c.name in seen:
                raise ConfigError(f"{path}: cells: name: {c.name!r} already used in {seen[c.name]}")
            seen[c.name] = path
            cells.append(c)
    return cells


def to_steps(changes: list[AdhesionChange]) -> tuple[AdhesionStep, ...]:
    return tuple(AdhesionStep(c.from_m, c.to_m, c.mu0) for c in changes)
