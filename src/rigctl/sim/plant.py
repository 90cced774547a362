"""The simulated plant: the model's real-time stepper behind one node object per DBC node, on a python-can bus.

One model frame (``sim.frame_s``, 1 ms) is: read the commands that have arrived → the safety chain, valve
controller and motor drive turn them into model inputs → the stepper advances the physics → the scenario's
adhesion and faults act → every message due now (its DBC ``GenMsgCycleTime``) is sent, in CAN-ID order.

Two clocks drive the same frame function. ``advance_to`` (lockstep) runs frames up to a target time as fast
as the CPU allows, frames stamped with simulated time: the same inputs and seed give the same bytes.
``run_realtime`` paces frames on the wall clock and adds frame-timing jitter. Ground truth goes to
``truth_sink``, never onto the bus.

Cost (``bench/bench_sim.py``): the nodes read the stepper's :class:`~rigctl.model.stepper.LiveState`, updated
in place; the full :class:`~rigctl.model.plant.PlantTruth` (adhesion peak, creep force, μ) is built only when
read (:attr:`SimPlant.truth`, the truth sink). On the lean bus the commands are taken in one
``drain_nowait`` and a frame's messages handed over in one ``send_owned_many``.
"""

from __future__ import annotations

import dataclasses
import operator
import random
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import can
import cantools.database

from rigctl.base.clock import Clock, LockstepClock, RealtimeClock
from rigctl.can.calibration import load_calibration
from rigctl.can.codec import FrameDecoder
from rigctl.can.config import BusConfig
from rigctl.can.dbc import load_dbc
from rigctl.model.friction import FrictionLaw, make_law
from rigctl.model.params import PlantParams
from rigctl.model.plant import PlantInputs, PlantTruth
from rigctl.model.stepper import LiveState, RealtimeStepper
from rigctl.sim.bus import LeanVirtualBus, open_virtual_pair
from rigctl.sim.config import SimConfig
from rigctl.sim.faults import FaultEvent, FaultInjector
from rigctl.sim.nodes import (
    AmplifierCalibration,
    DriveNode,
    ForceBeamNode,
    NodeContext,
    RollerEncoderNode,
    SafetyNode,
    SimNode,
    ValveNode,
    WheelEncoderNode,
)
from rigctl.sim.scenario import Scenario

_DECODE_CACHE_SIZE = 4096
_frame_id = operator.attrgetter("arbitration_id")
TruthSink = Callable[[PlantTruth, dict[str, Any]], None]
TruthRowSink = Callable[[float, tuple[Any, ...]], None]
RIGCTL = "RIGCTL"
_UNKNOWN_ID_CANDIDATES = (0x050, 0x3F0, 0x555, 0x7E0)
"""IDs an unknown-ID flood uses (those the DBC does not define); 0x050 outranks every sensor frame."""

_EXTRA_FIELDS = (
    "t_s",
    "brake_applied",
    "brake_t_s",
    "distance_since_brake_m",
    "mu0",
    "valve_setpoint_bar",
    "drive_torque_nm",
    "drive_enabled",
    "estop",
)
"""The numeric extras of :meth:`SimPlant._extras` (the truth log's), in its order."""
_TRUTH_ONLY = tuple(f.name for f in dataclasses.fields(PlantTruth) if f.name not in _EXTRA_FIELDS)
TRUTH_ROW_FIELDS = (*_TRUTH_ONLY, *_EXTRA_FIELDS)
"""Field names of a :attr:`SimPlant.truth_row_sink` row: the truth's fields (those the extras also have, ``t_s``
and ``mu0``, taken from the extras), then the numeric extras — the record a ``truth_sink`` that lays the
extras over the truth and keeps the numeric values builds (``tests/sim/test_sim_speedups.py`` holds the two
equal)."""
_truth_only = operator.itemgetter(
    *[i for i, f in enumerate(dataclasses.fields(PlantTruth)) if f.name in _TRUTH_ONLY]
)
"""The ``_TRUTH_ONLY`` values of :meth:`RealtimeStepper.truth_values`' tuple, in C."""


class PlantRig(Protocol):
    """The sections of the rig configuration the simulated plant reads (``rigctl.config.RigConfig`` has them).

    A protocol, not the assembled config: the plant sits below ``control`` and must not import it.
    """

    @property
    def plant(self) -> PlantParams: ...
    @property
    def can(self) -> BusConfig: ...
    @property
    def sim(self) -> SimConfig: ...


@dataclass(slots=True)
class _RxEntry:
    """One RIGCTL message the plant listens to: its layout, its consumers, its decoder and decoded payloads."""

    message: cantools.database.Message
    consumers: list[SimNode]
    decode: Callable[[bytes], dict[str, float]]
    """``rigctl.can.codec.FrameDecoder(message).decode``: cantools' values, its bit layout, less dispatch."""
    name: str = ""
    length: int = 0
    decoded: dict[bytes, dict[str, float]] = field(default_factory=dict)
    """Decoded payloads: rigctl repeats the same few set-points (16 counter values each)."""

    def __post_init__(self) -> None:
        self.name = self.message.name
        self.length = self.message.length


def _drive_load_inertia_kgm2(plant: Any, mass_kg: float) -> float:
    """The inertia the drive accelerates, on the roller shaft: the roller side (roller, this run's flywheel,
    gearbox and motor) and the wheelset rolling on it, reflected through the radius ratio."""
    from rigctl.model.plant import rig_constants

    k = rig_constants(plant, mass_kg)
    return float(
        k.roller_inertia_kgm2 + k.wheelset_inertia_kgm2 * (k.roller_radius_m / k.wheel_radius_m) ** 2
    )


class SimPlant:
    """The rig's nodes in software (see the module docstring). Not thread-safe: one thread drives it."""

    def __init__(
        self,
        rig: PlantRig,
        scenario: Scenario,
        bus: can.BusABC,
        *,
        mass_kg: float,
        seed: int | None = None,
        truth_sink: TruthSink | None = None,
        initial_speed_mps: float = 0.0,
        dbc: cantools.database.Database | None = None,
        calibration_path: str | Path | None = None,
    ) -> None:
        self.rig = rig
        self.scenario = scenario
        self.bus = bus
        self.mass_kg = mass_kg
        self.truth_sink = truth_sink
        self.truth_row_sink: TruthRowSink | None = None
        """The lean form of ``truth_sink`` (the run log's): called with the truth's ``t_s`` and a tuple of the
        values of :data:`TRUTH_ROW_FIELDS`, built without the :class:`PlantTruth` object and the extras dict
        (~4 µs a frame less). Called before ``truth_sink`` when both are set, at the same frames."""
        self.truth_every = 1
        """Call ``truth_sink`` on every ``truth_every``-th frame only (the first frame included): the truth
        (built lazily) and its extras cost a few µs a frame, which a log at a lower truth rate need not pay."""
        self.dbc = dbc or load_dbc(rig.can.dbc)
        self.seed = rig.sim.seed if seed is None else seed
        seed = self.seed
        self.frame_s = rig.sim.frame_s
        self._laws: dict[float, FrictionLaw] = {}
        self.mu0 = scenario.mu0
        self._adhesion_changes = bool(scenario.adhesion)
        """The scenario changes μ0 with the distance braked (before the brake is applied μ0 is the base)."""
        self.stepper = RealtimeStepper(rig.plant, mass_kg, self._law(scenario.mu0), frame_s=self.frame_s)
        valve = self.stepper.valve
        if rig.sim.valve.exhaust_time_constant_s is not None:
            valve.exhaust_time_constant_s = rig.sim.valve.exhaust_time_constant_s
        if rig.sim.valve.time_constant_s is not None:
            valve.time_constant_s = rig.sim.valve.time_constant_s
        if rig.sim.valve.dead_time_s is not None:
            valve.dead_time_s = rig.sim.valve.dead_time_s
        self.stepper.reset(initial_speed_mps, 0.0)
        self._k = 0
        self.roller_radius_m = rig.plant.geometry.roller_radius_m

        cal = load_calibration(calibration_path or rig.can.calibration).force_beam
        ctx = NodeContext(
            dbc=self.dbc,
            sim=rig.sim,
            seed=seed,
            roller_radius_m=self.roller_radius_m,
            wheel_radius_m=rig.plant.geometry.wheel_radius_m,
            drive_load_inertia_kgm2=_drive_load_inertia_kgm2(rig.plant, mass_kg),
            valve_time_constant_s=valve.time_constant_s,
            valve_dead_time_s=valve.dead_time_s,
            valve_exhaust_time_constant_s=valve.exhaust_time_constant_s,
        )
        self.wheel_encoder = WheelEncoderNode(ctx)
        self.roller_encoder = RollerEncoderNode(ctx)
        self.force_beam = ForceBeamNode(
            ctx, AmplifierCalibration(cal.offset_counts, cal.span_n_per_count, cal.rated_load_n)
        )
        self.valve = ValveNode(ctx)
        self.drive = DriveNode(ctx)
        self.safety = SafetyNode(ctx)
        self.nodes: list[SimNode] = [
            self.safety,
            self.wheel_encoder,
            self.force_beam,
            self.roller_encoder,
            self.valve,
            self.drive,
        ]
        by_target = {n.target: n for n in self.nodes}
        # Who consumes each RIGCTL frame: the heartbeat goes to every node, commands to their node.
        self._rx: dict[int, _RxEntry] = {}
        for msg in self.dbc.messages:
            if RIGCTL in msg.senders:
                receivers = {r for s in msg.signals for r in s.receivers}
                self._rx[msg.frame_id] = _RxEntry(
                    msg, [n for n in self.nodes if n.dbc_name in receivers], FrameDecoder(msg).decode
                )
        self._hb_id = self.dbc.get_message_by_name("RIGCTL_HEARTBEAT").frame_id
        defined = {m.frame_id for m in self.dbc.messages}
        self.faults = FaultInjector(
            list(scenario.faults),
            by_target,
            self.safety,
            valve,
            [i for i in _UNKNOWN_ID_CANDIDATES if i not in defined],
            self.dbc,
        )
        self.brake_t_s: float | None = None
        self._brake_angle_rad = 0.0
        self.distance_since_brake_m: float | None = None
        self.drive_torque_nm = 0.0
        self.valve_setpoint_bar = 0.0
        self.estop = False
        self.frames_sent = 0
        self.commands_received = 0
        self.late_frames = 0
        self._realtime = False
        self._jitter_rng = random.Random(f"{seed}:jitter")
        self._out: list[can.Message] = []
        self._inputs = PlantInputs()
        # The lean in-process bus offers a copy-free send of the plant's fresh frames and a one-call drain.
        if isinstance(bus, LeanVirtualBus):
            self._send_all: Callable[[list[can.Message]], None] = bus.send_owned_many
            self._take: Callable[[], list[can.Message]] = bus.drain_nowait
        else:
            self._send_all = self._send_each
            self._take = self._recv_all

    # ---- public ---------------------------------------------------------------------------------------------
    @property
    def truth(self) -> PlantTruth:
        """The model's full ground truth at the end of the last frame (built when first read)."""
        return self.stepper.truth

    @property
    def state(self) -> LiveState:
        """The model's state after the last frame (positions, speeds, pressure, brake force): the fields of
        :attr:`truth` the nodes use, updated in place every frame without building the truth."""
        return self.stepper.live

    @property
    def t_s(self) -> float:
        return self._k * self.frame_s

    @property
    def fault_events(self) -> list[FaultEvent]:
        return self.faults.events

    def advance_to(self, t_s: float) -> None:
        """Lockstep: take in the commands sent so far, then run model frames up to ``t_s`` (inclusive of a
        frame ending within 1 ns of it), publishing every frame due on the way stamped with simulated time."""
        frame = self.frame_s
        while (self._k + 1) * frame <= t_s + 1e-9:
            self._frame()

    def run_realtime(self, stop: threading.Event, clock: Clock | None = None) -> None:
        """Wall clock: one model frame per ``frame_s`` until ``stop`` is set. Frames are sent at their
        schedule plus a half-normal jitter (``sim.timing.jitter_s``), stamped with ``time.time()`` as the
        kernel would. A frame that starts late is run at once (the physics keeps wall time) and counted."""
        self._realtime = True
        rt = clock or RealtimeClock()
        t0 = rt.now_s() - self.t_s
        jitter = self.rig.sim.timing.jitter_s
        try:
            while not stop.is_set():
                due = t0 + (self._k + 1) * self.frame_s
                now = rt.now_s()
                if now > due + self.frame_s:
                    self.late_frames += 1
                else:
                    extra = abs(self._jitter_rng.gauss(0.0, jitter)) if jitter > 0.0 else 0.0
                    # Plain sleep, never the clock's spin: in one process a spinning plant thread would
                    # hold the GIL the control loop needs (the OS wake-up latency is frame jitter too).
                    remaining = due + extra - now
                    if remaining > 0.0:
                        time.sleep(remaining)
                self._frame()
        finally:
            self._realtime = False

    # ---- one model frame ----------------------------------------------------------------------------------
    def _law(self, mu0: float) -> FrictionLaw:
        law = self._laws.get(mu0)
        if law is None:
            law = make_law(self.scenario.friction_law, mu0, self.scenario.velocity_scale_mps)
            self._laws[mu0] = law
        return law

    def _send_each(self, frames: list[can.Message]) -> None:
        send = self.bus.send
        for frame in frames:
            send(frame)

    def _recv_all(self) -> list[can.Message]:
        """Every pending frame of a bus without ``drain_nowait`` (python-can's ``recv(0)`` until None)."""
        frames = []
        recv = self.bus.recv
        while (msg := recv(0.0)) is not None:
            frames.append(msg)
        return frames

    def _drain(self, t_s: float) -> None:
        frames = self._take()
        if not frames:
            return
        rx = self._rx
        hb_id = self._hb_id
        for msg in frames:
            entry = rx.get(msg.arbitration_id)
            if entry is None or msg.is_error_frame or msg.is_remote_frame:
                continue
            if msg.dlc != entry.length:
                continue  # a real node drops a frame of the wrong length
            data = bytes(msg.data)
            cache = entry.decoded
            values = cache.get(data)
            if values is None:
                try:
                    signals = entry.decode(data)
                except Exception:  # cantools raises several error types on malformed data
                    continue
                values = {k: float(v) for k, v in signals.items()}
                if len(cache) >= _DECODE_CACHE_SIZE:
                    cache.clear()
                cache[data] = values
            self.commands_received += 1
            if msg.arbitration_id == hb_id:
                for node in entry.consumers:
                    node.on_rigctl_heartbeat(values, t_s)
            else:
                name = entry.name
                for node in entry.consumers:
                    node.on_command(name, values, t_s)

    def _frame(self) -> None:
        k = self._k
        frame_s = self.frame_s
        t_now = k * frame_s
        self._drain(t_now)
        stepper = self.stepper
        live = stepper.live  # the nodes read positions, speeds, pressure, force: no PlantTruth per frame
        valve, drive = self.valve, self.drive
        estop = self.safety.update(k, t_now, live.roller_omega_radps * self.roller_radius_m)
        self.estop = valve.estop = drive.estop = estop
        stepper.valve.exhaust_open = estop  # the chain's exhaust valve dumps the caliper, stuck spool or not
        setpoint = valve.update(t_now, live.caliper_pressure_bar)
        self.valve_setpoint_bar = setpoint
        if setpoint > 0.0 and self.brake_t_s is None:
            self.brake_t_s = t_now
            self._brake_angle_rad = live.roller_angle_rad
            self.distance_since_brake_m = 0.0
            self.faults.on_brake_applied(t_now)
        torque = drive.update(t_now, live.roller_omega_radps, frame_s)
        self.drive_torque_nm = torque
        inputs = self._inputs  # one reused object: the stepper only reads it during advance()
        inputs.pressure_cmd_bar = setpoint
        inputs.roller_drive_torque_nm = torque
        stepper.advance(inputs)
        self._k = k = k + 1
        t_s = k * frame_s

        if self.brake_t_s is not None:
            self.distance_since_brake_m = (
                live.roller_angle_rad - self._brake_angle_rad
            ) * self.roller_radius_m
            if self._adhesion_changes:
                mu0 = self.scenario.mu0_at(self.distance_since_brake_m)
                if mu0 != self.mu0:
                    self.mu0 = mu0
                    stepper.set_law(self._law(mu0))
        faults = self.faults
        if faults.phase_pending:  # time_base: phase faults wait for rigctl's phase, as the bus shows it
            faults.observe_phase(t_s, self.safety.rigctl_state, drive.enable_cmd and not drive.torque_off_cmd)
        if faults.pending:
            faults.update(k, t_s, live.caliper_pressure_bar)

        out = self._out
        out.clear()
        for node in self.nodes:
            if node.next_due_k <= k:
                node.collect_due(k, live, out)
        if faults.flooding:
            faults.flood_frames(t_s, out)
        if out:
            if len(out) > 1:
                out.sort(key=_frame_id)  # arbitration: lowest ID first (sort is stable)
            if self._realtime:
                stamp = time.time()
                for frame in out:
                    frame.timestamp = stamp
            self._send_all(out)
            self.frames_sent += len(out)
        if (self.truth_sink is not None or self.truth_row_sink is not None) and (
            self.truth_every == 1 or (k - 1) % self.truth_every == 0
        ):
            if self.truth_row_sink is not None:
                values = stepper.truth_values()
                self.truth_row_sink(values[0], _truth_only(values) + self._extras_row(t_s))
            if self.truth_sink is not None:
                self.truth_sink(stepper.truth, self._extras(t_s))

    def _extras_row(self, t_s: float) -> tuple[Any, ...]:
        """The numeric values of :meth:`_extras`, in ``_EXTRA_FIELDS`` order (the truth row's tail)."""
        brake_t_s = self.brake_t_s
        return (
            t_s,
            brake_t_s is not None,
            brake_t_s,
            self.distance_since_brake_m,
            self.mu0,
            self.valve_setpoint_bar,
            self.drive_torque_nm,
            self.drive.enabled,
            self.estop,
        )

    def _extras(self, t_s: float) -> dict[str, Any]:
        """Simulator-side truth beside the model's: what the nodes did and what the scenario is doing."""
        return {
            "t_s": t_s,
            "brake_applied": self.brake_t_s is not None,
            "brake_t_s": self.brake_t_s,
            "distance_since_brake_m": self.distance_since_brake_m,
            "mu0": self.mu0,
            "valve_setpoint_bar": self.valve_setpoint_bar,
            "drive_torque_nm": self.drive_torque_nm,
            "drive_enabled": self.drive.enabled,
            "estop": self.estop,
            "faults_active": self.faults.active,
        }


def make_lockstep(
    rig: PlantRig,
    scenario: Scenario,
    *,
    mass_kg: float,
    seed: int | None = None,
    truth_sink: TruthSink | None = None,
    initial_speed_mps: float = 0.0,
    channel: str | None = None,
) -> tuple[SimPlant, LockstepClock, can.BusABC]:
    """A plant on a fresh in-process ``virtual`` bus (unique channel, preserved timestamps) and a lockstep
    clock whose waits advance it. Returns (plant, clock, the bus rigctl uses). Shut both buses down after
    use: ``rigctl_bus.shutdown(); plant.bus.shutdown()``."""
    plant_bus, rigctl_bus = open_virtual_pair(channel, single_thread=True)
    try:
        plant = SimPlant(
            rig,
            scenario,
            plant_bus,
            mass_kg=mass_kg,
            seed=seed,
            truth_sink=truth_sink,
            initial_speed_mps=initial_speed_mps,
        )
    except BaseException:
        rigctl_bus.shutdown()
        plant_bus.shutdown()
        raise
    clock = LockstepClock(plant.advance_to)
    return plant, clock, rigctl_bus
