"""The rig as the control loop sees it (ros2_control's "hardware component"): ``read`` → readings,
``write`` ← command. The simulated plant and the rig are the same thing here: a python-can bus.

The devices are a table (:data:`DEVICES`): each row names the :class:`RigReadings` field (and the
``RigHardware`` attribute) of one device, its name in checks, and how to build its driver. Everything that
goes over all devices — routing frames by ID, the validation channels, the cycle's readings, ``all_valid``,
``RigReadings.devices()`` — is derived from the table, by name, so adding a device is its driver class (in its
own module), one row, and its field in :class:`RigReadings`; a row without its field (or the reverse) fails at
import, never by a shifted field.

``read(now_s)`` drains every pending frame without blocking (``bus.recv(0.0)`` until None: the one read path,
on any python-can bus), routes it to its device driver by ID, validates it, and returns one
:class:`RigReadings`; ``write(cmd, now_s)`` sends the command frames that are due at their DBC cycle times
(and at once when a safety-relevant field changes: drive enable / torque off, rigctl's state and e-stop
request) with ``bus.send``. Nothing here raises into the loop: bus faults go to :class:`BusHealth`, bad frames
to each driver's counts.

Cost (``bench/bench_can.py``): this runs every 1 ms, so the per-frame path is lean — frames are decoded with
cantools' compiled layouts (:mod:`rigctl.can.codec`) and a device without a new frame returns its previous
reading object (only staleness re-judged; treat readings as read-only).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, cast

import can
from cantools.database.can import Database

from rigctl.base.errors import ConfigError
from rigctl.base.slots import plain_slots
from rigctl.can.calibration import Calibration, load_calibration
from rigctl.can.config import BusConfig, EncoderEstimatorConfig
from rigctl.can.dbc import RIGCTL_NODE, ROLLER_ENC, WHEEL_ENC, load_dbc
from rigctl.can.faults import BusHealth
from rigctl.can.limits import DEFAULT_STALE_FACTOR
from rigctl.can.validate import RxChannel
from rigctl.drivers.device import Device, FrameHandler
from rigctl.drivers.drive import Drive, DriveReading
from rigctl.drivers.encoder import EncoderReading, IncrementalEncoder
from rigctl.drivers.force_beam import ForceBeam, ForceReading
from rigctl.drivers.safety import ControllerState, Safety, SafetyReading
from rigctl.drivers.valve import Valve, ValveReading, ValveSetpoint
from rigctl.drivers.wsp_ecu import EcuReading, WspEcu
from rigctl.model.params import GeometryParams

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
    """One per cycle. Every device reading has ``valid``/``stale`` flags and its error counts. The fields
    between ``t_s`` and ``bus`` are the devices of :data:`DEVICES`, one per row, by the row's name."""

    t_s: float
    wheel: EncoderReading
    roller: EncoderReading
    force: ForceReading
    valve: ValveReading
    drive: DriveReading
    safety: SafetyReading
    ecu: EcuReading
    """The external WSP ECU (valid and fresh when no run expects one: ``drivers/wsp_ecu.py``)."""
    bus: BusHealth
    frames_read: int
    """Frames drained by this ``read`` (error frames and unknown IDs included)."""

    @property
    def all_valid(self) -> bool:
        return all(rd.valid for _, rd in self.devices())

    def devices(self) -> tuple[tuple[str, Any], ...]:
        """(name, reading) of every device, in the order checks report them; each has ``valid``/``stale``."""
        return tuple((row.label, getattr(self, row.field)) for row in DEVICES)


@dataclass(frozen=True, slots=True)
class DeviceSetup:
    """What a device's driver is built from (a row's ``build`` picks what it needs)."""

    db: Database
    calibration: Calibration
    stale_factor: float
    encoder: EncoderEstimatorConfig | None
    valve_rate_limit_bar_per_s: float | None
    geometry: GeometryParams


@dataclass(frozen=True, slots=True)
class DeviceRow:
    field: str
    """The device's :class:`RigReadings` field and :class:`RigHardware` attribute."""
    label: str
    """Its name in checks, problems and logs (``RigReadings.devices()``)."""
    build: Callable[[DeviceSetup], Device]


DEVICES: tuple[DeviceRow, ...] = (
    DeviceRow(
        "wheel",
        "wheel_encoder",
        lambda s: IncrementalEncoder(
            s.db,
            WHEEL_ENC,
            radius_m=s.geometry.wheel_radius_m,
            cfg=s.encoder,
            stale_factor=s.stale_factor,
            accel_change_check=True,
        ),
    ),
    DeviceRow(
        "roller",
        "roller_encoder",
        lambda s: IncrementalEncoder(
            s.db, ROLLER_ENC, radius_m=s.geometry.roller_radius_m, cfg=s.encoder, stale_factor=s.stale_factor
        ),
    ),
    DeviceRow(
        "force",
        "force_beam",
        lambda s: ForceBeam(s.db, s.calibration.force_beam, stale_factor=s.stale_factor),
    ),
    DeviceRow(
        "valve",
        "valve",
        lambda s: Valve(
            s.db,
            s.calibration.valve,
            rate_limit_bar_per_s=s.valve_rate_limit_bar_per_s,
            stale_factor=s.stale_factor,
        ),
    ),
    DeviceRow("drive", "drive", lambda s: Drive(s.db, stale_factor=s.stale_factor)),
    DeviceRow("safety", "safety", lambda s: Safety(s.db, stale_factor=s.stale_factor)),
    DeviceRow("ecu", "wsp_ecu", lambda s: WspEcu(s.db, stale_factor=s.stale_factor)),
)
"""The rig's devices: one row each (see the module docstring)."""


def _device_fields() -> tuple[str, ...]:
    """The device fields of :class:`RigReadings` in their order, checked against :data:`DEVICES` by name:
    the readings are built positionally (cheaper) in this order, which is derived here, never kept by hand."""
    names = [f.name for f in fields(RigReadings)]
    inner = tuple(names[1:-2])
    if names[0] != "t_s" or names[-2:] != ["bus", "frames_read"] or set(inner) != {r.field for r in DEVICES}:
        raise TypeError(
            f"RigReadings' device fields {inner} and the DEVICES table {[r.field for r in DEVICES]} disagree"
        )
    return inner


_DEVICE_FIELDS = _device_fields()


def _readings_builder(names: tuple[str, ...]) -> Callable[..., RigReadings]:
    """``build(now_s, readers, bus, n)``: one :class:`RigReadings` from the device readers given in ``names``'
    order, as a straight call ``RigReadings(now_s, r0(now_s), ..., bus, n)`` generated from the field names
    (this runs every cycle: a generated call beats unpacking a list into the constructor by ~0.35 µs)."""
    args = ", ".join(f"r{i}" for i in range(len(names)))
    calls = ", ".join(f"r{i}(now_s)" for i in range(len(names)))
    src = (
        f"def build(now_s, readers, bus, n):\n    {args}, = readers\n    return RR(now_s, {calls}, bus, n)\n"
    )
    if plain_slots(RigReadings):
        # a plain slots class (not a compiled build's native one): ``object.__new__`` and a slot store per
        # field, in the constructor's order (the readers called in it), not its ``__init__``: ~0.8k
        # instructions a cycle less (cachegrind, CPython 3.11)
        stores = "".join(f"    rr.{f} = r{i}(now_s)\n" for i, f in enumerate(names))
        src = (
            f"def build(now_s, readers, bus, n):\n    {args}, = readers\n    rr = new(RR)\n"
            f"    rr.t_s = now_s\n{stores}    rr.bus = bus\n    rr.frames_read = n\n    return rr\n"
        )
    env: dict[str, Any] = {"RR": RigReadings, "new": object.__new__}
    exec(compile(src, "<rigctl.drivers.hardware readings builder>", "exec"), env)
    return cast("Callable[..., RigReadings]", env["build"])


_build_readings = _readings_builder(_DEVICE_FIELDS)


class RigHardware:
    # the devices, one per row of DEVICES (set from the table; declared here for their types)
    wheel: IncrementalEncoder
    roller: IncrementalEncoder
    force: ForceBeam
    valve: Valve
    drive: Drive
    safety: Safety
    ecu: WspEcu

    def __init__(
        self,
        bus: can.BusABC,
        *,
        calibration: Calibration | str | Path | None = None,
        dbc: Database | None = None,
        on_frame: FrameTap | None = None,
        stale_factor: float = DEFAULT_STALE_FACTOR,
        encoder: EncoderEstimatorConfig | None = None,
        valve_rate_limit_bar_per_s: float | None = None,
        geometry: GeometryParams | None = None,
    ) -> None:
        """``geometry``: the rolling radii the encoders' surface speeds use — the rig config's
        ``plant.geometry`` (the backend passes it); None = the model's defaults, the shipped rig's."""
        self.bus = bus
        self.db = db = dbc if dbc is not None else load_dbc()
        if not isinstance(calibration, Calibration):
            calibration = load_calibration(calibration)
        self.calibration = calibration
        self.on_frame = on_frame
        self.health = BusHealth()
        setup = DeviceSetup(
            db, calibration, stale_factor, encoder, valve_rate_limit_bar_per_s, geometry or GeometryParams()
        )
        self.devices: dict[str, Device] = {row.field: row.build(setup) for row in DEVICES}
        """Field name → driver, in table order."""
        route: dict[int, FrameHandler] = {}
        for name, dev in self.devices.items():
            setattr(self, name, dev)
            for fid, handler in dev.routes().items():
                if fid in route:
                    raise ConfigError(f"DBC frame 0x{fid:03X} is routed to two devices (the second: {name})")
                route[fid] = handler
        # rigctl's own TX IDs: it never receives its own frames, so anything on them is another sender
        for m in db.messages:
            if RIGCTL_NODE in m.senders and m.frame_id not in route:
                route[m.frame_id] = self._masquerade_handler(m.name)
        self._route = route
        self._readers = tuple(self.devices[name].reading for name in _DEVICE_FIELDS)
        self._closed = False

    @classmethod
    def open(
        cls,
        cfg: BusConfig,
        *,
        stale_factor: float = DEFAULT_STALE_FACTOR,
        on_frame: FrameTap | None = None,
        geometry: GeometryParams | None = None,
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
            geometry=geometry,
        )

    def _masquerade_handler(self, name: str) -> FrameHandler:
        health = self.health

        def on_own_id(msg: can.Message, now_s: float) -> None:
            health.on_masquerade(msg, name)

        return on_own_id

    def rx_channels(self) -> list[RxChannel]:
        """Every received message's validation channel, device by device in table order."""
        return [ch for dev in self.devices.values() for ch in dev.rx_channels()]

    # ------------------------------------------------------------------ read
    def poll(self, now_s: float) -> int:
        """Drain and route every pending frame (``bus.recv(0.0)`` until None); returns how many were read.
        ``read`` calls this."""
        health = self.health
        if health.bus_gone and self._closed:
            return 0
        recv = self.bus.recv
        route = self._route
        tap = self.on_frame
        n = 0
        while True:
            try:
                msg = recv(0.0)
            except (can.CanError, OSError, ValueError) as exc:
                health.on_recv_error(exc)
                break
            if msg is None:
                break
            n += 1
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
        health.frames_rx += n
        return n

    def read(self, now_s: float) -> RigReadings:
        n = self.poll(now_s)
        return _build_readings(now_s, self._readers, self.health.snapshot(), n)

    # ----------------------------------------------------------------- write
    def _send(self, msg: can.Message) -> bool:
        try:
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

    def send(self, msg: can.Message) -> bool:
        """Send one frame now (health counted, tapped to the log); False if the bus refused it. For frames
        outside ``write``'s command set (the external ECU's inputs)."""
        return self._send(msg)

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

    def request_estop_reset(self, now_s: float) -> bool:
        """Send one ``RIGCTL_ESTOP_RESET`` (the e-stop latch reset request) if its DBC cycle (100 ms) has
        passed since the last one; True if it went out. Calling it every cycle is safe: the requests go out at
        most at the message's rate. SAFETY accepts one only with every cause gone and the roller at rest:
        watch ``safety.estop`` and ``safety.reset_refused`` in the next readings. Call it when a run ended at
        rest and the operator confirmed, never automatically on a moving rig."""
        safety = self.safety
        if safety.reset_tx.due(now_s) and self._send(safety.reset_frame(now_s)):
            safety.reset_tx.mark_sent(now_s)
            return True
        return False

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
