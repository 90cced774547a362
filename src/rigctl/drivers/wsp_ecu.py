"""An external wheel slide protection ECU on the bus (``antiskid.controller: external``): the device under test.

rigctl is the rig; the ECU is a node like the others. rigctl sends it the controller's inputs
(``WSP_INPUTS``: wheel and reference speeds, creepage estimate, brake force, demand, phase) and takes its
pressure command from ``WSP_COMMAND``, whose Counter echoes the inputs' Counter (so an answer is matched to
the inputs it answers). Both the command and ``HB_WSP_ECU`` are validated like every other node's frames
(:class:`~rigctl.can.validate.RxChannel`: DLC, DBC ranges, rolling counter, staleness).

The ECU is optional: only a run with the external controller expects it (``expected``). Until then its
reading is valid and fresh, so pre-flight, ``rigctl check`` and the device list are those of the rig without
an ECU; its channels are listed (``rx_channels``) only when expected.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from operator import itemgetter

import can
from cantools.database.can import Database

from rigctl.can.limits import DEFAULT_STALE_FACTOR
from rigctl.can.tx import TxChannel
from rigctl.can.validate import RxChannel
from rigctl.drivers.device import FrameHandler

WSP_INPUTS = "WSP_INPUTS"
WSP_COMMAND = "WSP_COMMAND"
HB_WSP_ECU = "HB_WSP_ECU"
NODE = "WSP_ECU"


@dataclass(slots=True)
class EcuReading:
    t_s: float
    """When the last accepted command arrived (NaN: none yet)."""
    pressure_cmd_bar: float
    """The ECU's last accepted pressure command (NaN: none yet)."""
    active: bool
    counter: int
    """Counter of the last accepted command (-1: none yet)."""
    commands: int
    """Commands accepted so far."""
    heartbeat_alive: bool
    state: int
    """The ECU's HB_WSP_ECU State (NodeState), -1 before its first heartbeat."""
    expected: bool
    valid: bool
    stale: bool


class WspEcu:
    """The ECU's driver: its inputs frame out, its command and heartbeat in."""

    def __init__(self, db: Database, *, stale_factor: float = DEFAULT_STALE_FACTOR) -> None:
        self.cmd = RxChannel(db.get_message_by_name(WSP_COMMAND), stale_factor=stale_factor)
        self.hb = RxChannel(db.get_message_by_name(HB_WSP_ECU), stale_factor=stale_factor)
        self.tx = TxChannel(db.get_message_by_name(WSP_INPUTS))
        self._pick = itemgetter(*self.cmd.indices("PressureCmd", "Active", "Counter"))
        self._hb_pick = itemgetter(*self.hb.indices("State"))
        self.expected = False
        """Set by the external controller's port: only then do the ECU's frames matter."""
        self.pressure_cmd_bar = math.nan
        self.active = False
        self.counter = -1
        self.commands = 0
        self.state = -1
        self.last_cmd_s = math.nan
        self._frames = 0
        """Frames handled (accepted or not): what the reading depends on while no ECU is expected."""
        self._idle: EcuReading | None = None
        self._idle_frames = -1

    def routes(self) -> Mapping[int, FrameHandler]:
        return {self.cmd.frame_id: self.handle_command, self.hb.frame_id: self.handle_heartbeat}

    def rx_channels(self) -> Sequence[RxChannel]:
        return (self.cmd, self.hb) if self.expected else ()

    def channels(self) -> Sequence[RxChannel]:
        """Both channels, expected or not (a wall-clock run's stale floor is set on them before the brake)."""
        return (self.cmd, self.hb)

    def handle_command(self, msg: can.Message, now_s: float) -> None:
        self._frames += 1
        v = self.cmd.accept_fast(msg, now_s)
        if v is None:
            return
        p, active, counter = self._pick(v)
        self.pressure_cmd_bar = float(p)
        self.active = bool(active)
        self.counter = int(counter)
        self.commands += 1
        self.last_cmd_s = now_s

    def handle_heartbeat(self, msg: can.Message, now_s: float) -> None:
        self._frames += 1
        v = self.hb.accept_fast(msg, now_s)
        if v is not None:
            self.state = int(self._hb_pick(v))

    def inputs_frame(
        self,
        *,
        wheel_speed_mps: float,
        ref_speed_mps: float,
        creepage: float,
        brake_force_n: float,
        demand_bar: float,
        phase: int,
        now_s: float,
    ) -> can.Message:
        """The next WSP_INPUTS frame (values clamped to the DBC's ranges); ``mark_sent`` after sending."""
        tx = self.tx
        tx.set("WheelSpeed", wheel_speed_mps)
        tx.set("RefSpeed", ref_speed_mps)
        tx.set("Creepage", creepage)
        tx.set("BrakeForce", brake_force_n)
        tx.set("Demand", demand_bar)
        tx.set("Phase", float(phase))
        return tx.build(now_s)

    def reading(self, now_s: float) -> EcuReading:
        if not self.expected:  # no ECU in this run: the same reading until a frame of it comes (every cycle)
            idle = self._idle
            if idle is None or self._idle_frames != self._frames:
                idle = self._idle = EcuReading(
                    self.last_cmd_s, self.pressure_cmd_bar, self.active, self.counter, self.commands, True,
                    self.state, False, True, False,
                )  # fmt: skip
                self._idle_frames = self._frames
            return idle
        alive = not self.hb.is_stale(now_s)
        fault = self.state == 3  # NodeState.FAULT
        return EcuReading(
            self.last_cmd_s, self.pressure_cmd_bar, self.active, self.counter, self.commands, alive,
            self.state, True, alive and not fault, not alive,
        )  # fmt: skip
