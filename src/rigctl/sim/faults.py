"""Fault injection: turns a scenario's fault list into start/stop actions on the nodes and the model's valve.

Each fault has a window [start, end) on the run's time base. ``time_base: brake`` faults are placed when the
plant reports brake application (the first non-vent valve set-point); ``time_base: run`` faults from the
start; ``time_base: phase`` faults when the plant first sees rigctl enter their ``phase`` on the bus
(:meth:`FaultInjector.observe_phase`). Every start and stop is recorded as an event (kind, target, t_s) for
the ground-truth log.

What each kind does on the bus (docs/sim.md has the table):
  sensor_dropout  target node sends nothing (heartbeat included) for duration_s
  frozen_value    target keeps sending with a rolling counter, its measured values stop changing
  noise_burst     Gaussian noise of ``amplitude`` on the target's main signal for duration_s
  spike           one frame of the target's main signal offset by ``amplitude``
  counter_reset   target reboots: silent for duration_s (default 50 ms), then counters/position/uptime from 0
  stuck_valve     the caliper pressure stays at ``value_bar`` (default: where it is) whatever is commanded
  slow_valve      the valve's lag and dead time multiplied by ``factor``
  unknown_id_flood frames with IDs the DBC does not define at ``rate_hz``
  estop           the e-stop button is pressed (released after duration_s; the latch stays until reset)
  rogue_command   another sender on rigctl's own VALVE_CMD (target valve, ``value_bar``, default 8 bar) or
                  DRIVE_CMD (target drive, enabled at ``amplitude`` m/s, default 20) at the message's cycle;
                  the node obeys it (rigctl sees a masquerade on its own ID)
  rogue_estop_clear another sender on SAFETY_ESTOP reporting "no e-stop" at its cycle (hides a latched
                  e-stop; rigctl sees interleaved counters: a counter fault)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import can
from cantools.database.can import Database

from rigctl.can.codec import FrameEncoder
from rigctl.can.dbc import (
    COUNTER_MODULO,
    COUNTER_SIGNAL,
    DRIVE_CMD,
    SAFETY_ESTOP,
    VALVE_CMD,
    cycle_time_s,
    load_dbc,
)
from rigctl.can.limits import VALVE_MAX_BAR
from rigctl.sim.nodes.base import SimNode
from rigctl.sim.nodes.safety import SafetyNode
from rigctl.sim.scenario import Fault

DEFAULT_REBOOT_S = 0.05
ROGUE_DRIVE_SPEED_MPS = 20.0
"""``rogue_command`` on the drive without an ``amplitude``: the speed set-point the rogue sends."""
_SENDING_KINDS = frozenset({"unknown_id_flood", "rogue_command", "rogue_estop_clear"})
"""Kinds that put frames of their own on the bus (the plant's :meth:`FaultInjector.flood_frames`)."""
_EPS = 1e-9
_HB_PHASE = {2: "spinup", 3: "settle", 4: "brake", 5: "release"}
"""RIGCTL_HEARTBEAT.State values (drivers/rig.dbc VAL_ table) of the phases a ``time_base: phase`` fault can
name. The DBC has no COAST: rigctl reports SETTLE, and coast is SETTLE with the drive commanded torque off."""


def phase_seen(rigctl_state: int, drive_torque_commanded: bool) -> str | None:
    """rigctl's manoeuvre phase as the plant sees it on the bus: its heartbeat's ``State``, and for coast
    (reported as SETTLE) the drive command without torque. None for states no fault is anchored to."""
    phase = _HB_PHASE.get(rigctl_state)
    if phase == "settle" and not drive_torque_commanded:
        return "coast"
    return phase


class ValveModel(Protocol):
    """The model valve's attributes the injector changes (``RealtimeStepper.valve``)."""

    time_constant_s: float
    dead_time_s: float
    stuck_bar: float | None


@dataclass
class ActiveFault:
    fault: Fault
    index: int
    start_s: float | None = None
    end_s: float | None = None
    started: bool = False
    ended: bool = False
    saved: dict[str, Any] = field(default_factory=dict)
    next_flood_s: float = 0.0


@dataclass(frozen=True, slots=True)
class FaultEvent:
    t_s: float
    index: int
    kind: str
    target: str | None
    action: str
    """``start`` or ``end``."""


class FaultInjector:
    """Applies the scenario's faults as simulated time passes; call :meth:`update` once per model frame."""

    def __init__(
        self,
        faults: list[Fault],
        nodes: dict[str, SimNode],
        safety: SafetyNode,
        valve: ValveModel,
        unknown_ids: list[int],
        dbc: Database | None = None,
    ) -> None:
        self.dbc = dbc if dbc is not None else load_dbc()
        self.nodes = nodes
        self.safety = safety
        self.valve = valve
        self.unknown_ids = unknown_ids or [0x7F0]
        self.faults = [ActiveFault(f, i) for i, f in enumerate(faults)]
        self.events: list[FaultEvent] = []
        self._flood_seq = 0
        self._k = 0
        self.pending = True
        """Some fault has not ended yet (the plant skips :meth:`update` otherwise)."""
        self.flooding = False
        """An unknown-ID flood or a rogue sender is on (the plant calls :meth:`flood_frames`)."""
        self.phase_pending = any(af.fault.time_base == "phase" for af in self.faults)
        """Some ``time_base: phase`` fault waits for its phase (the plant calls :meth:`observe_phase`)."""
        self.phase: str | None = None
        """rigctl's phase as last seen on the bus (while :attr:`phase_pending`)."""
        for af in self.faults:
            if af.fault.time_base == "run":
                self._place(af, 0.0)
        self._refresh_flags()

    @staticmethod
    def _place(af: ActiveFault, origin_s: float) -> None:
        af.start_s = origin_s + af.fault.at_s
        dur = af.fault.duration_s
        if af.fault.kind == "counter_reset":
            dur = None  # the reboot is instantaneous; its duration is the boot (silent) time
        elif af.fault.kind == "spike":
            dur = None
        af.end_s = None if dur is None else af.start_s + dur

    def _refresh_flags(self) -> None:
        self.pending = any(not af.ended for af in self.faults)
        self.flooding = any(
            af.fault.kind in _SENDING_KINDS and af.started and not af.ended for af in self.faults
        )

    def on_brake_applied(self, t_s: float) -> None:
        for af in self.faults:
            if af.fault.time_base == "brake" and af.start_s is None:
                self._place(af, t_s)

    def observe_phase(self, t_s: float, rigctl_state: int, drive_torque_commanded: bool) -> None:
        """Place the ``time_base: phase`` faults of the phase rigctl is in now (first entry only), from what
        the bus shows: the last RIGCTL_HEARTBEAT ``State`` and whether DRIVE_CMD asks for torque."""
        phase = phase_seen(rigctl_state, drive_torque_commanded)
        if phase is None or phase == self.phase:
            return
        self.phase = phase
        for af in self.faults:
            if af.fault.time_base == "phase" and af.fault.phase == phase and af.start_s is None:
                self._place(af, t_s)
        self.phase_pending = any(af.fault.time_base == "phase" and af.start_s is None for af in self.faults)

    @property
    def active(self) -> list[str]:
        """Kinds (with target) of the faults active now, for the truth log."""
        return [
            f"{af.fault.kind}:{af.fault.target}" if af.fault.target else af.fault.kind
            for af in self.faults
            if af.started and not af.ended
        ]

    def update(self, k: int, t_s: float, caliper_pressure_bar: float) -> None:
        """Start and end the faults whose time has come at frame ``k`` (time ``t_s``)."""
        self._k = k
        changed = False
        for af in self.faults:
            if af.start_s is None or af.ended:
                continue
            if not af.started and t_s >= af.start_s - _EPS:
                af.started = changed = True
                self._start(af, t_s, caliper_pressure_bar)
                self.events.append(FaultEvent(t_s, af.index, af.fault.kind, af.fault.target, "start"))
                if af.fault.kind in ("spike", "counter_reset"):
                    af.ended = True
                    continue
            if af.started and af.end_s is not None and t_s >= af.end_s - _EPS:
                af.ended = changed = True
                self._end(af)
                self.events.append(FaultEvent(t_s, af.index, af.fault.kind, af.fault.target, "end"))
        if changed:
            self._refresh_flags()

    def _node(self, af: ActiveFault) -> SimNode:
        assert af.fault.target is not None
        return self.nodes[af.fault.target]

    def _start(self, af: ActiveFault, t_s: float, caliper_pressure_bar: float) -> None:
        f = af.fault
        kind = f.kind
        if kind == "sensor_dropout":
            self._node(af).silent = True
        elif kind == "frozen_value":
            self._node(af).freeze()
        elif kind in ("noise_burst", "spike"):
            node = self._node(af)
            amplitude = f.amplitude if f.amplitude is not None else node.default_amplitude(kind)
            if kind == "noise_burst":
                node.noise_amplitude = amplitude * node.amplitude_scale
            else:
                node.spike_amplitude = amplitude * node.amplitude_scale
        elif kind == "counter_reset":
            self._node(af).reboot(self._k, f.duration_s if f.duration_s is not None else DEFAULT_REBOOT_S)
        elif kind == "stuck_valve":
            af.saved["stuck_bar"] = self.valve.stuck_bar
            self.valve.stuck_bar = f.value_bar if f.value_bar is not None else caliper_pressure_bar
        elif kind == "slow_valve":
            af.saved["time_constant_s"] = self.valve.time_constant_s
            af.saved["dead_time_s"] = self.valve.dead_time_s
            self.valve.time_constant_s *= f.factor
            self.valve.dead_time_s *= f.factor
        elif kind in _SENDING_KINDS:
            af.next_flood_s = t_s
        elif kind == "estop":
            self.safety.press()

    def _end(self, af: ActiveFault) -> None:
        kind = af.fault.kind
        if kind == "sensor_dropout":
            self._node(af).silent = False
        elif kind == "frozen_value":
            self._node(af).unfreeze()
        elif kind == "noise_burst":
            self._node(af).noise_amplitude = 0.0
        elif kind == "stuck_valve":
            self.valve.stuck_bar = af.saved.get("stuck_bar")
        elif kind == "slow_valve":
            self.valve.time_constant_s = af.saved["time_constant_s"]
            self.valve.dead_time_s = af.saved["dead_time_s"]
        elif kind == "estop":
            self.safety.release()

    def _rogue_frames(self, af: ActiveFault, t_s: float, out: list[can.Message]) -> None:
        """A rogue sender's frames due by ``t_s``, at its message's DBC cycle, with its own rolling counter;
        a rogue command also reaches its node, which obeys the last command it received."""
        f = af.fault
        if f.kind == "rogue_estop_clear":
            name, values = SAFETY_ESTOP, {}
        elif f.target == "valve":
            bar = f.value_bar if f.value_bar is not None else VALVE_MAX_BAR
            name, values = VALVE_CMD, {"PressureSetpoint": bar, "Vent": 0}
        else:
            speed = f.amplitude if f.amplitude is not None else ROGUE_DRIVE_SPEED_MPS
            name, values = DRIVE_CMD, {"SpeedSetpoint": speed, "Enable": 1, "TorqueOff": 0}
        msg = self.dbc.get_message_by_name(name)
        encoder = af.saved.get("encoder")
        if encoder is None:
            af.saved["encoder"] = encoder = FrameEncoder(msg)
        signals = {s.name: 0 for s in msg.signals} | values
        period = cycle_time_s(msg)
        while af.next_flood_s <= t_s + _EPS:
            counter = af.saved.get("counter", 0)
            af.saved["counter"] = (counter + 1) % COUNTER_MODULO
            signals[COUNTER_SIGNAL] = counter
            data = encoder.encode(signals)
            out.append(
                can.Message(
                    timestamp=t_s, arbitration_id=msg.frame_id, is_extended_id=False, dlc=len(data), data=data
                )
            )
            if f.target is not None:
                self.nodes[f.target].on_command(name, {k: float(v) for k, v in signals.items()}, t_s)
            af.next_flood_s += period

    def flood_frames(self, t_s: float, out: list[can.Message]) -> None:
        """Frames due by ``t_s`` from every active flood (unknown IDs, evenly spaced at ``rate_hz``) and rogue
        sender (:meth:`_rogue_frames`)."""
        for af in self.faults:
            if af.fault.kind not in _SENDING_KINDS or not af.started or af.ended:
                continue
            if af.fault.kind != "unknown_id_flood":
                self._rogue_frames(af, t_s, out)
                continue
            period = 1.0 / af.fault.rate_hz
            while af.next_flood_s <= t_s + _EPS:
                can_id = af.fault.can_id
                if can_id is None:
                    can_id = self.unknown_ids[self._flood_seq % len(self.unknown_ids)]
                payload = bytes((self._flood_seq >> (8 * i)) & 0xFF for i in range(8))
                self._flood_seq += 1
                out.append(
                    can.Message(
                        timestamp=t_s,
                        arbitration_id=can_id,
                        is_extended_id=False,
                        dlc=8,
                        data=payload,
                        check=False,
                    )
                )
                af.next_flood_s += period
