"""What the loop talks to: the rig's bus, or the simulated plant on an in-process bus — behind one object.

``open_backend`` returns the hardware interface, the clock and (on the simulated plant) the plant itself.
``rigctl run``, ``rigctl check`` and ``rigctl calibrate`` all use it, so the three see the rig identically.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, Literal

import can

from rigctl.base.clock import Clock, LockstepClock, RealtimeClock
from rigctl.base.errors import ConfigError
from rigctl.can.dbc import load_dbc
from rigctl.can.limits import check_rig_against_dbc
from rigctl.config import RigConfig, wall_clock_tolerances
from rigctl.drivers.hardware import FrameTap, RigCommand, RigHardware, RigReadings
from rigctl.sim.scenario import Scenario

BackendKind = Literal["sim", "can"]
ClockKind = Literal["lockstep", "realtime"]
TruthSink = Callable[[Any, dict[str, Any]], None]


@dataclass
class Backend:
    hw: RigHardware
    clock: Clock
    plant: Any | None = None
    """The :class:`~rigctl.sim.plant.SimPlant` on the simulated backend, else None."""
    kind: BackendKind = "sim"
    owns_plant: bool = True
    """False when the plant outlives this run (a rig that is not restarted between runs)."""
    _thread: threading.Thread | None = None
    _stop: threading.Event = field(default_factory=threading.Event)

    @property
    def lockstep(self) -> bool:
        return self.clock.lockstep

    def start(self) -> None:
        """Start the plant thread of a realtime simulated backend (no-op otherwise)."""
        if self._thread is not None and not self._thread.is_alive():
            self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread.is_alive():
            self._thread.join(timeout=2.0)
        with contextlib.suppress(Exception):
            self.hw.close()
        if self.plant is not None and self.owns_plant:
            with contextlib.suppress(Exception):
                self.plant.bus.shutdown()

    def hold(self, cmd: RigCommand, seconds: float, period_s: float) -> Iterator[RigReadings]:
        """Send ``cmd`` every ``period_s`` for ``seconds`` (rigctl's heartbeat goes with it, so the nodes see a
        live controller) and yield each cycle's readings: the fixed-command loop of check and calibrate."""
        hw, clock = self.hw, self.clock
        t0 = t = clock.now_s()
        while t - t0 < seconds:
            r = hw.read(t)
            hw.write(cmd, t)
            yield r
            t += period_s
            clock.sleep_until(t)
            t = max(t, clock.now_s())

    def __enter__(self) -> Backend:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def apply_stale_floor(hw: RigHardware, floor_s: float) -> None:
    """No input counts as stale sooner than ``floor_s`` on a wall-clock run (see SafetyConfig); the external
    WSP ECU's channels too, which join the run's only at the brake application."""
    for ch in (*hw.rx_channels(), *hw.ecu.channels()):
        ch.set_stale_floor(floor_s)


def open_backend(
    rig: RigConfig,
    *,
    kind: BackendKind = "sim",
    clock: ClockKind = "realtime",
    scenario: Scenario | None = None,
    mass_kg: float = 96.0,
    seed: int | None = None,
    interface: str | None = None,
    channel: str | None = None,
    on_frame: FrameTap | None = None,
    truth_sink: TruthSink | None = None,
    start_wall_ns: int | None = None,
    plant: Any | None = None,
) -> Backend:
    """Open the rig (``kind="can"``) or a simulated plant (``kind="sim"``, lockstep or realtime).

    ``plant``: an existing lockstep :class:`~rigctl.sim.plant.SimPlant` to connect to instead of a new one
    (consecutive runs on one rig that is not restarted); this run then does not shut it down."""
    start_wall_ns = time.time_ns() if start_wall_ns is None else start_wall_ns
    stale_factor = rig.safety.stale_factor
    sim = kind == "sim"
    db = load_dbc(rig.can.dbc)
    # the rig config against its DBC: loop rate, plant frame and valve (rigctl.can.limits)
    try:
        check_rig_against_dbc(
            db,
            loop_rate_hz=rig.loop.rate_hz,
            sim_frame_s=rig.sim.frame_s if sim else None,
            plant_valve_bar=(rig.plant.valve.min_regulated_bar, rig.plant.valve.max_regulated_bar)
            if sim
            else None,
        )
    except ConfigError as e:  # name the rig file, as every other config error does
        raise ConfigError(f"{rig.source}: {e}" if rig.source is not None else str(e)) from None
    if kind == "can":
        if clock == "lockstep":
            raise ConfigError("--clock lockstep needs the simulated plant (--backend sim)")
        cfg = rig.can.model_copy(
            update={k: v for k, v in (("interface", interface), ("channel", channel)) if v}
        )
        hw = RigHardware.open(cfg, stale_factor=stale_factor, on_frame=on_frame, geometry=rig.plant.geometry)
        apply_stale_floor(hw, wall_clock_tolerances(rig, simulated_plant=False)[0])
        return Backend(hw=hw, clock=RealtimeClock(), kind="can")

    from rigctl.sim.plant import SimPlant, make_lockstep
    from rigctl.sim.scenario import load_scenario

    scenario = scenario or load_scenario(None)
    owns_plant = plant is None
    if plant is not None:
        from rigctl.sim.bus import LeanVirtualBus

        if clock != "lockstep":
            raise ConfigError("an existing simulated plant can only be reused in lockstep")
        bus: can.BusABC = LeanVirtualBus(
            channel=plant.bus.channel_id, preserve_timestamps=True, single_thread=True
        )
        clk: Clock = LockstepClock(plant.advance_to, start_wall_ns=start_wall_ns, start_s=plant.truth.t_s)
        thread = None
    elif clock == "lockstep":
        plant, _, bus = make_lockstep(rig, scenario, mass_kg=mass_kg, seed=seed, truth_sink=truth_sink)
        clk = LockstepClock(plant.advance_to, start_wall_ns=start_wall_ns)
        thread = None
    else:
        from rigctl.sim.bus import open_virtual_pair

        plant_bus, bus = open_virtual_pair()
        rt = RealtimeClock()
        clk = rt
        plant = SimPlant(rig, scenario, plant_bus, mass_kg=mass_kg, seed=seed, truth_sink=truth_sink)
        thread = None
    hw = RigHardware(
        bus,
        dbc=db,  # the rig config's DBC, the same one the simulated plant's nodes speak
        geometry=rig.plant.geometry,
        calibration=rig.can.calibration,
        on_frame=on_frame,
        stale_factor=stale_factor,
        encoder=rig.can.encoder,
        valve_rate_limit_bar_per_s=rig.can.valve_rate_limit_bar_per_s,
    )
    backend = Backend(hw=hw, clock=clk, plant=plant, kind="sim", owns_plant=owns_plant)
    if clock == "realtime":
        apply_stale_floor(hw, wall_clock_tolerances(rig, simulated_plant=True)[0])
        thread = threading.Thread(
            target=plant.run_realtime, args=(backend._stop, clk), name="sim-plant", daemon=True
        )
        backend._thread = thread
    return backend
