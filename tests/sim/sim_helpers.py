"""A tiny stand-in for rigctl on the bus (heartbeat + commands, no control loop) and frame recording."""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import can

from rigctl.base.clock import LockstepClock
from rigctl.can.dbc import load_dbc
from rigctl.config import RigConfig, load_rig_config
from rigctl.sim.plant import SimPlant, make_lockstep
from rigctl.sim.scenario import Scenario

DB = load_dbc()
BUSY = 4  # RIGCTL_HEARTBEAT.State BRAKING


@dataclass
class Frame:
    t_s: float
    frame_id: int
    data: bytes

    def decode(self) -> dict[str, float]:
        return DB.get_message_by_frame_id(self.frame_id).decode(self.data, decode_choices=False)  # type: ignore[return-value]


@dataclass
class RigctlStub:
    """Sends what rigctl sends, at the DBC cycle times, with rolling counters; records every frame received.

    ``pressure_bar(t)`` is the valve set-point (< 1 bar is sent as Vent), ``drive(t)`` returns (enable,
    speed set-point m/s, torque_off). ``heartbeat(t)`` False stops the heartbeat (a dead controller).
    """

    bus: can.BusABC
    pressure_bar: Callable[[float], float] = lambda t: 0.0
    drive: Callable[[float], tuple[bool, float, bool]] = lambda t: (False, 0.0, True)
    heartbeat: Callable[[float], bool] = lambda t: True
    state: int = BUSY
    frames: list[Frame] = field(default_factory=list)
    _k: int = 0
    _counters: dict[str, int] = field(default_factory=dict)

    def _send(self, name: str, values: dict[str, Any], t_s: float) -> None:
        msg = DB.get_message_by_name(name)
        c = self._counters.get(name, 0)
        self._counters[name] = (c + 1) % 16
        data = msg.encode({**values, "Counter": c})
        self.bus.send(
            can.Message(timestamp=t_s, arbitration_id=msg.frame_id, data=data, is_extended_id=False)
        )

    def send_due(self, t_s: float) -> None:
        k = self._k
        self._k += 1
        if k % 10 == 0 and self.heartbeat(t_s):
            self._send("RIGCTL_HEARTBEAT", {"State": self.state, "EstopRequest": 0, "Errors": 0}, t_s)
        p = self.pressure_bar(t_s)
        vent = p < 1.0
        self._send("VALVE_CMD", {"PressureSetpoint": 0.0 if vent else min(p, 8.0), "Vent": int(vent)}, t_s)
        if k % 10 == 0:
            en, sp, off = self.drive(t_s)
            self._send("DRIVE_CMD", {"SpeedSetpoint": sp, "Enable": int(en), "TorqueOff": int(off)}, t_s)

    def drain(self) -> None:
        while (m := self.bus.recv(0.0)) is not None:
            self.frames.append(Frame(m.timestamp, m.arbitration_id, bytes(m.data)))

    def of(self, name: str) -> list[Frame]:
        fid = DB.get_message_by_name(name).frame_id
        return [f for f in self.frames if f.frame_id == fid]

    def digest(self) -> str:
        h = hashlib.sha256()
        for f in self.frames:
            h.update(f"{f.t_s:.9f}|{f.frame_id:x}|".encode())
            h.update(f.data)
        return h.hexdigest()


@dataclass
class Run:
    plant: SimPlant
    clock: LockstepClock
    stub: RigctlStub
    truths: list[Any] = field(default_factory=list)
    extras: list[dict[str, Any]] = field(default_factory=list)

    def run_until(self, t_end_s: float, stop: Callable[[Run], bool] | None = None) -> None:
        frame = self.plant.frame_s
        while self.clock.now_s() < t_end_s - 1e-12:
            t = self.clock.now_s()
            self.stub.send_due(t)
            self.clock.sleep_until(round(t / frame) * frame + frame)
            self.stub.drain()
            if stop is not None and stop(self):
                return

    def close(self) -> None:
        self.stub.bus.shutdown()
        self.plant.bus.shutdown()


def start(
    scenario: Scenario,
    *,
    rig: RigConfig | None = None,
    mass_kg: float = 96.0,
    seed: int = 0,
    initial_speed_mps: float = 12.42,
    keep_truth: bool = False,
    **stub_kw: Any,
) -> Run:
    rig = rig or load_rig_config()
    truths: list[Any] = []
    extras: list[dict[str, Any]] = []

    def sink(truth: Any, extra: dict[str, Any]) -> None:
        truths.append(truth)
        extras.append(extra)

    plant, clock, bus = make_lockstep(
        rig,
        scenario,
        mass_kg=mass_kg,
        seed=seed,
        truth_sink=sink if keep_truth else None,
        initial_speed_mps=initial_speed_mps,
    )
    return Run(plant, clock, RigctlStub(bus, **stub_kw), truths, extras)
