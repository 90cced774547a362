"""The rig as the control loop sees it (ros2_control's "hardware component"): ``read`` → readings,
``write`` ← command. The simulated plant and the rig are the same thing here: a python-can bus.

``read(now_s)`` drains every pending frame without blocking, routes it to its device driver by ID, validates
it, and returns one :class:`RigReadings`; ``write(cmd, now_s)`` sends the command frames that are due at
their DBC cycle times (and at once when a safety-relevant field changes: drive enable / torque off, rigctl's
state and e-stop request). Nothing here raises into the loop: bus faults go to :class:`BusHealth`, bad
frames to each driver's counts.

Cost (``bench/bench_can.py``): this runs every 1 ms, so the per-frame path is lean — frames are decoded with
cantools' compiled layouts (:mod:`rigctl.can.codec`), a device without a new frame returns its previous
reading object (only staleness re-judged; treat readings as read-only), and a bus that offers
``drain_nowait()`` (:class:`rigctl.sim.bus.LeanVirtualBus`, the lockstep plant's bus) is drained in one call
instead of python-can's generic ``BusABC.recv`` loop (same frames: used only while the bus has no software
filters, where repeated ``recv(0.0)`` is exactly "pop every pending frame"; a bus with only ``recv_nowait()``
is drained through that), and, without a frame tap, sent frames
go through its ``send_owned`` (the receiver gets the frame object itself rather than a copy of it). Any other
bus (SocketCAN) is read with ``recv(0.0)`` and written with ``send`` unchanged.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
from cantools.database.can import Database

from rigctl.can.calibration import Calibration, load_calibration
from rigctl.can.config import BusConfig, EncoderEstimatorConfig
from rigctl.can.dbc import ROLLER_ENC, WHEEL_ENC, load_dbc
from rigctl.can.faults import BusHealth
from rigctl.can.validate import RxChannel
from rigctl.drivers.drive import Drive, DriveReading
from rigctl.drivers.encoder import EncoderReading, IncrementalEncoder
from rigctl.drivers.force_beam import ForceBeam, ForceReading
from rigctl.drivers.safety import ControllerState, Safety, SafetyReading
from rigctl.drivers.valve import Valve, ValveReading, ValveSetpoint

FrameTap = Callable[[can.Message, str], None]


@dataclass(slots=True)
class RigCommand:
    pressure_cmd_bar: float = 0.0
    """After interlocks; 0 (or anything below 1 bar) vents."""
    drive_enable: bool = False
    drive_speed_setpoint_mps: float = 0.0
    """Roller surface speed."""
    drive_torque_off: bool = True
    """Coast / safe torque off; overrides ``drive_enable``."""
    controller_state: int = int(ControllerState.IDLE)
    """For RIGCTL_HEARTBEAT.State (:class:`~rigctl.drivers.safety.ControllerState`)."""
    estop_request: bool = False
    """Ask SAFETY to latch the e-stop (RIGCTL_HEARTBEAT.EstopRequest)."""
    controller_errors: int = 0
    """RIGCTL_HEARTBEAT.Errors bits (:class:`~rigctl.drivers.safety.ControllerError`)."""


@dataclass(slots=True)
class RigReadings:
    """One per cycle. Every device reading has ``valid``/``stale`` flags and its error counts."""

    t_s: float
    wheel: EncoderReading
    roller: EncoderReading
    force: ForceReading
    valve: ValveReading
    drive: DriveReading
    safety: SafetyReading
    bus: BusHealth
    frames_read: int
    """Frames drained by this ``read`` (error frames and unknown IDs included)."""

    @property
    def all_valid(self) -> bool:
        return (
            self.wheel.valid
            and self.roller.valid
            and self.force.valid
            and self.valve.valid
            and self.drive.valid
            and self.safety.valid
        )

    def devices(self) -> tuple[tuple[str, Any], ...]:
        """(name, reading) of every device, in the order checks report them; each has ``valid``/``stale``."""
        return (
            ("wheel_encoder", self.wheel),
            ("roller_encoder", self.roller),
            ("force_beam", self.force),
            ("valve", self.valve),
            ("drive", self.drive),
            ("safety", self.safety),
        )


class RigHardware:
    def __init__(
        self,
        bus: can.BusABC,
        *,
        calibration: Calibration | str | Path | None = None,
        dbc: Database | None = None,
        on_frame: FrameTap | None = None,
        stale_factor: float = 2.5,
        encoder: EncoderEstimatorConfig | None = None,
        valve_rate_limit_bar_per_s: float | None = None,
    ) -> None:
        self.bus = bus
        self.db = db = dbc if dbc is not None else load_dbc()
        if not isinstance(calibration, Calibration):
            calibration = load_calibration(calibration)
        self.calibration = calibration
        self.on_frame = on_frame
        self.health = BusHealth()
        self.wheel = IncrementalEncoder(db, WHEEL_ENC, cfg=encoder, stale_factor=stale_factor)
        self.roller = IncrementalEncoder(db, ROLLER_ENC, cfg=encoder, stale_factor=stale_factor)
        self.force = ForceBeam(db, calibration.force_beam, stale_factor=stale_factor)
        self.valve = Valve(
            db, calibration.valve, rate_limit_bar_per_s=valve_rate_limit_bar_per_s, stale_factor=stale_factor
        )
        self.drive = Drive(db, stale_factor=stale_factor)
        self.safety = Safety(db, stale_factor=stale_factor)
        route: dict[int, Callable[[can.Message, float], None]] = {
            self.wheel.rx.frame_id: self.wheel.handle,
            self.roller.rx.frame_id: self.roller.handle,
            self.force.rx.frame_id: self.force.handle,
            self.valve.rx.frame_id: self.valve.handle,
            self.drive.rx.frame_id: self.drive.handle,
            self.safety.rx.frame_id: self.safety.handle,
        }
        for fid in self.safety.hb_by_id:
            route[fid] = self.safety.handle_heartbeat
        self._route = route
        self._closed = False
        nowait = getattr(bus, "recv_nowait", None)
        self._recv_nowait: Callable[[], can.Message | None] | None = nowait if callable(nowait) else None
        drain = getattr(bus, "drain_nowait", None)
        self._drain_nowait: Callable[[], list[can.Message]] | None = drain if callable(drain) else None
        owned = getattr(bus, "send_owned", None)
        self._send_owned: Callable[[can.Message], None] | None = owned if callable(owned) else None

    @classmethod
    def open(
        cls, cfg: BusConfig, *, stale_factor: float = 2.5, on_frame: FrameTap | None = None
    ) -> RigHardware:
        """Open the bus of ``cfg`` and the drivers with its DBC, calibration file and estimator settings."""
        from rigctl.can.bus import open_bus

        db = load_dbc(cfg.dbc)
        return cls(
            open_bus(cfg, db=db),
            calibration=cfg.calibration,
            dbc=db,
            on_frame=on_frame,
            stale_factor=stale_factor,
            encoder=cfg.encoder,
            valve_rate_limit_bar_per_s=cfg.valve_rate_limit_bar_per_s,
        )

    def rx_channels(self) -> list[RxChannel]:
        """Every received message's validation channel: the devices', then the node heartbeats by node name."""
        chans = [self.wheel.rx, self.roller.rx, self.force.rx, self.valve.rx, self.drive.rx, self.safety.rx]
        chans += [ch for _, ch in sorted(self.safety.hb_by_id.values(), key=lambda x: x[0])]
        return chans

    # ------------------------------------------------------------------ read
    def poll(self, now_s: float) -> int:
        """Drain and route every pending frame; returns how many were read. ``read`` calls this."""
        bus = self.bus
        health = self.health
        if health.bus_gone and self._closed:
            return 0
        drain = self._drain_nowait
        frames: list[can.Message] = []
        if drain is not None and not bus.filters:
            # LeanVirtualBus without software filters: the whole queue in one call (what recv(0.0) until
            # None would return, frame by frame).
            try:
                frames = drain()
            except (can.CanError, OSError, ValueError) as exc:
                health.on_recv_error(exc)
                return 0
        else:
            nowait = self._recv_nowait
            if nowait is not None and bus.filters:
                nowait = None  # software filters: BusABC.recv's own semantics
            while True:
                try:
                    msg = nowait() if nowait is not None else bus.recv(0.0)
                except (can.CanError, OSError, ValueError) as exc:
                    health.on_recv_error(exc)
                    break
                if msg is None:
                    break
                frames.append(msg)
        if frames:
            self._route_all(frames, now_s)
        n = len(frames)
        health.frames_rx += n
        return n

    def _route_all(self, frames: list[can.Message], now_s: float) -> None:
        """Tap, validate and hand each frame taken off the bus to its device driver (both paths of :meth:`poll`)."""
        health = self.health
        route = self._route
        tap = self.on_frame
        for msg in frames:
            if tap is not None:
                tap(msg, "rx")
            if msg.is_error_frame:
                health.on_error_frame(msg)
                continue
            handler = None if msg.is_extended_id or msg.is_remote_frame else route.get(msg.arbitration_id)
            if handler is None:
                health.unknown_ids += 1
                health.last_unknown_id = msg.arbitration_id
                continue
            handler(msg, now_s)

    def read(self, now_s: float) -> RigReadings:
        n = self.poll(now_s)
        return RigReadings(  # positionally (cheaper), in field order
            now_s,
            self.wheel.reading(now_s),
            self.roller.reading(now_s),
            self.force.reading(now_s),
            self.valve.reading(now_s),
            self.drive.reading(now_s),
            self.safety.reading(now_s),
            self.health.snapshot(),
            n,
        )

    # ----------------------------------------------------------------- write
    def _send(self, msg: can.Message) -> bool:
        # A frame nobody else sees after sending (no tap) can be handed to a bus that takes ownership
        # (LeanVirtualBus.send_owned: the receiver gets this object instead of a copy, as send would give).
        owned = self._send_owned if self.on_frame is None else None
        try:
            if owned is not None:
                owned(msg)
            else:
                self.bus.send(msg)
        except (can.CanError, OSError, ValueError) as exc:
            if isinstance(exc, can.CanError):
                self.health.on_send_error(exc)
            else:
                self.health.on_send_error(can.CanOperationError(str(exc), getattr(exc, "errno", None)))
            return False
        self.health.frames_tx += 1
        if self.on_frame is not None:
            self.on_frame(msg, "tx")
        return True

    def write(self, cmd: RigCommand, now_s: float) -> ValveSetpoint:
        """Send the due command frames; returns the valve set-point actually framed this cycle."""
        valve = self.valve
        sp = valve.shape(cmd.pressure_cmd_bar, now_s)
        if valve.tx.due(now_s) and self._send(valve.frame(sp, now_s)):
            valve.tx.mark_sent(now_s)

        drive = self.drive
        enable = cmd.drive_enable and not cmd.drive_torque_off
        last_en, _, last_off = drive.last_command
        changed = enable != last_en or cmd.drive_torque_off != last_off
        if (changed or drive.tx.due(now_s)) and self._send(
            drive.frame(enable, cmd.drive_speed_setpoint_mps, cmd.drive_torque_off, now_s)
        ):
            drive.tx.mark_sent(now_s)

        safety = self.safety
        state = int(cmd.controller_state)
        changed = (state, bool(cmd.estop_request)) != safety.last_sent
        if (changed or safety.tx.due(now_s)) and self._send(
            safety.frame(state, cmd.estop_request, cmd.controller_errors, now_s)
        ):
            safety.tx.mark_sent(now_s)
        return sp

    def close(self) -> None:
        """Shut the bus down (idempotent). Send a safe command first if the rig may still be moving."""
        if self._closed:
            return
        self._closed = True
        try:
            self.bus.shutdown()
        except (can.CanError, OSError) as exc:
            self.health.note(f"shutdown: {exc}")

    def __enter__(self) -> RigHardware:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
