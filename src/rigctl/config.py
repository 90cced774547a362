"""Validated configuration: YAML files in, typed pydantic models out, errors that name the field and the rule.

Each lower part's section lives beside the code that uses it (``model.params``, ``can.config``,
``sim.config``); the loop's and the safety's sections live here, because ``control`` (above this module)
reads the assembled config and a section inside ``control`` would make a package cycle.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, PrivateAttr, model_validator

from rigctl.base.paths import CALIBRATION_FILE, rig_config_file
from rigctl.base.yamlio import StrictModel, load_yaml
from rigctl.can.config import BusConfig
from rigctl.can.limits import DEFAULT_STALE_FACTOR, VALVE_MAX_BAR, VALVE_MIN_BAR, VENTED_BAR
from rigctl.model.params import PlantParams
from rigctl.sim.config import SimConfig


class RealtimeSettings(StrictModel):
    """Optional OS real-time settings, off by default (need privileges; see docs/safety.md)."""

    sched_fifo_priority: int | None = Field(None, ge=1, le=99, description="SCHED_FIFO priority, None = off")
    mlockall: bool = False
    cpu_affinity: list[Annotated[int, Field(ge=0, le=4095)]] | None = Field(
        None, min_length=1, description="CPUs the control thread may run on"
    )


class LoopConfig(StrictModel):
    rate_hz: float = Field(1000.0, ge=10.0, le=10_000.0, description="control rate")
    overrun_trip_s: float | None = Field(
        None,
        gt=0.0,
        le=1.0,
        description="loop watchdog: a cycle this late trips the safe state; None = from safety.host_profile",
    )
    realtime: RealtimeSettings = Field(default_factory=RealtimeSettings)
    gil_switch_interval_s: float = Field(
        0.0005,
        gt=0.0,
        le=0.01,
        description="sys.setswitchinterval for realtime runs (other threads yield sooner)",
    )


class SafetyConfig(StrictModel):
    """What a fault does, and the limits no controller can change."""

    fail_safe_brake: Literal["apply", "vent", "hold"] = Field(
        "apply",
        description="brake on a fault: apply fail_safe_pressure_bar, vent, or hold the last pressure command",
    )
    fail_safe_pressure_bar: float = Field(3.0, ge=VALVE_MIN_BAR, le=VALVE_MAX_BAR)
    stale_factor: float = Field(
        DEFAULT_STALE_FACTOR,
        ge=1.5,
        le=20.0,
        description="an input is stale after this many of its DBC cycle times",
    )
    host_profile: Literal["rt", "shared-host"] = Field(
        "rt",
        description="the host's scheduling: 'rt' (a PREEMPT_RT rig PC: inputs stale after stale_factor cycle "
        "times, loop trips 5 ms late) or 'shared-host' (a loaded non-RT machine: 0.1 s floors)",
    )
    stale_floor_realtime_s: float | None = Field(
        None,
        ge=0.0,
        le=5.0,
        description="on wall-clock runs no input is stale sooner than this; None = from host_profile",
    )
    max_speed_kmh: float = Field(400.0, gt=0, le=400.0, description="rig design limit, full scale")
    max_axle_load_t: float = Field(25.0, gt=0, le=25.0, description="rig design limit, full scale")
    overspeed_margin: float = Field(0.10, ge=0.0, le=0.5, description="trip above (1+margin)·V0")
    overspeed_min_mps: float = Field(
        0.5,
        ge=0.0,
        le=5.0,
        description="… and never closer than this above V0: a drive's spin-up overshoot is about the same "
        "in m/s at any V0 (it grows with the load's inertia: the simulated drive's plain PI loop overshoots "
        "0.07-0.20 m/s at 12 t and 0.10-0.36 m/s at 25 t), so at low V0 a relative margin alone trips on a "
        "healthy spin-up",
    )
    preflight_timeout_s: float = Field(3.0, gt=0, le=60)
    preflight_max_speed_mps: float = Field(
        0.05, gt=0, le=1.0, description="rig must stand still at pre-flight"
    )
    preflight_max_pressure_bar: float = Field(
        VENTED_BAR, gt=0, le=1.0, description="valve must be vented at pre-flight"
    )
    tare_s: float = Field(0.2, gt=0, le=5, description="force beam tare averaging time at zero pressure")
    valve_noise_bar: float = Field(
        0.1,
        gt=0,
        le=1.0,
        description="valve pressure plausibility and tracking: how far a reading may leave what the valve's "
        "physics allows (the pressure sensor's noise: 0.01 bar rms gives 0.1); a noisier sensor needs more",
    )
    stuck_force_frames: int = Field(
        40,
        ge=0,
        le=10_000,
        description="identical force-beam ADC values for this many frames = frozen; 0 = off",
    )
    stop_hold_s: float = Field(
        0.05, ge=0, le=5, description="roller below stop speed this long counts as stopped"
    )

    @model_validator(mode="after")
    def _tare_fits_in_preflight(self) -> SafetyConfig:
        # the tare is the last pre-flight step: the nodes' first frames and the checks at rest come first
        if self.tare_s > self.preflight_timeout_s - PREFLIGHT_BEFORE_TARE_S:
            raise ValueError(
                f"tare_s {self.tare_s:g} s does not fit in preflight_timeout_s {self.preflight_timeout_s:g} s "
                f"(rule: tare_s ≤ preflight_timeout_s − {PREFLIGHT_BEFORE_TARE_S:g} s)"
            )
        return self


PREFLIGHT_BEFORE_TARE_S = 0.5
"""Pre-flight time kept for what comes before the tare (every node heard, readings plausible at rest)."""


HOST_PROFILES: dict[str, dict[str, float]] = {
    "rt": {"stale_floor_realtime_s": 0.0, "overrun_trip_s": 0.005},
    "shared-host": {"stale_floor_realtime_s": 0.1, "overrun_trip_s": 0.1},
}
"""What each host profile means for wall-clock runs (docs/safety.md, "Wall-clock runs")."""


class RigConfig(StrictModel):
    """The whole rig: physics, bus, loop, safety, and the simulated plant's realism."""

    plant: PlantParams = Field(default_factory=PlantParams)
    can: BusConfig = Field(default_factory=BusConfig)
    loop: LoopConfig = Field(default_factory=LoopConfig)
    safety: SafetyConfig = Field(default_factory=SafetyConfig)
    sim: SimConfig = Field(default_factory=SimConfig)

    _source: Path | None = PrivateAttr(default=None)

    @property
    def source(self) -> Path | None:
        """The file this configuration was loaded from (None when built in code): the checks made later,
        at start-up, against its DBC name it, as a load error does."""
        return self._source


def load_rig_config(path: str | Path | None = None) -> RigConfig:
    """Load the rig configuration: ``path`` (a file, or a rig folder holding ``rig.yaml``), else the user's
    rig (``--rig`` / ``$RIGCTL_RIG``), else the shipped ``configs/rig.yaml``.

    The files it names are resolved here, once: a relative ``can.dbc`` / ``can.calibration`` is relative to
    the rig file's folder (not the working directory), and ``can.calibration: null`` means that folder's
    ``calibration.yaml`` when there is one (else the shipped default).
    """
    file = rig_config_file(path)
    cfg = resolve_rig_files(load_yaml(RigConfig, file), file.parent)
    cfg._source = file
    return cfg


def resolve_rig_files(cfg: RigConfig, folder: Path) -> RigConfig:
    """``cfg`` with its DBC and calibration paths made absolute against ``folder`` (see load_rig_config)."""
    update: dict[str, Path] = {}
    if cfg.can.dbc is not None and not cfg.can.dbc.is_absolute():
        update["dbc"] = folder / cfg.can.dbc
    cal = cfg.can.calibration
    if cal is None:
        if (folder / CALIBRATION_FILE).is_file():
            update["calibration"] = folder / CALIBRATION_FILE
    elif not cal.is_absolute():
        update["calibration"] = folder / cal
    if not update:
        return cfg
    return cfg.model_copy(update={"can": cfg.can.model_copy(update=update)})


def wall_clock_tolerances(rig: RigConfig, *, simulated_plant: bool) -> tuple[float, float]:
    """(stale floor, overrun trip) of a wall-clock run: the explicit settings, else the host profile's. A
    simulated plant running in wall-clock time beside rigctl is never on an RT host's budget (the plant shares
    the machine), so it takes the shared-host profile unless the config sets numbers."""
    profile = HOST_PROFILES["shared-host" if simulated_plant else rig.safety.host_profile]
    floor = rig.safety.stale_floor_realtime_s
    overrun = rig.loop.overrun_trip_s
    return (
        profile["stale_floor_realtime_s"] if floor is None else floor,
        profile["overrun_trip_s"] if overrun is None else overrun,
    )
