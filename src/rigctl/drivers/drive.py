"""Motor drive on the left roller (``DRIVE_CMD`` out, ``DRIVE_STATUS`` in).

The set-point is the roller surface speed (m/s, R = 0.18 m), clamped to [0, 50] m/s (the DBC's limits; the
rig's design limit, 400 km/h full scale = 49.7 m/s, is the interlock's job). ``torque_off`` (coast / safe
torque off) overrides ``enable``; a NaN set-point commands torque off. A cycle without a new status frame
returns the previous reading object with only its staleness re-judged, so treat readings as read-only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import itemgetter

import can
from cantools.database.can import Database

from rigctl.can.dbc import DRIVE_CMD, DRIVE_STATUS
from rigctl.can.limits import DEFAULT_STALE_FACTOR
from rigctl.can.tx import TxChannel
from rigctl.can.validate import RxChannel
from rigctl.drivers.device import SingleMessageDevice


@dataclass(slots=True)
class DriveReading:
    t_s: float
    speed_mps: float
    """Roller surface speed from the drive's own encoder (NaN before the first frame)."""
    torque_nm: float
    enabled: bool
    torque_off: bool
    at_speed: bool
    fault: bool
    """Any fault bit, or the drive's own command timeout."""
    fault_overcurrent: bool
    fault_overtemp: bool
    fault_encoder: bool
    fault_dc_link: bool
    cmd_timeout: bool
    valid: bool
    stale: bool
    counter_error: bool
    counter_fault: bool
    """``RxChannel.counter_fault`` (counters enforced): the reading is not ``valid`` while it holds."""
    frames: int
    errors: int
    counter_errors: int


class Drive(SingleMessageDevice):
    def __init__(self, db: Database, *, stale_factor: float = DEFAULT_STALE_FACTOR) -> None:
        self.rx = RxChannel(db.get_message_by_name(DRIVE_STATUS), stale_factor=stale_factor)
        self._pick = itemgetter(
            *self.rx.indices(
                "Speed",
                "Torque",
                "Enabled",
                "TorqueOffActive",
                "AtSpeed",
                "FaultOvercurrent",
                "FaultOvertemp",
                "FaultEncoder",
                "FaultDcLink",
                "CmdTimeout",
            )
        )
        self.tx = TxChannel(db.get_message_by_name(DRIVE_CMD))
        self._speed = math.nan
        self._torque = math.nan
        self._bits: tuple[bool, ...] = (False,) * 8
        self.last_command: tuple[bool, float, bool] = (False, 0.0, True)
        """(enable, speed set-point m/s, torque off) as last framed."""
        self._cached: DriveReading | None = None
        self._cached_frames = -1

    def frame(self, enable: bool, speed_mps: float, torque_off: bool, now_s: float) -> can.Message:
        if speed_mps != speed_mps:
            enable, speed_mps, torque_off = False, 0.0, True
        tx = self.tx
        tx.set("SpeedSetpoint", speed_mps)
        tx.values["Enable"] = 1 if enable else 0
        tx.values["TorqueOff"] = 1 if torque_off else 0
        self.last_command = (enable, float(tx.values["SpeedSetpoint"]), torque_off)
        return tx.build(now_s)

    def handle(self, msg: can.Message, now_s: float) -> None:
        v = self.rx.accept_fast(msg, now_s)
        if v is None:
            return
        speed, torque, *bits = self._pick(v)
        self._speed = float(speed)
        self._torque = float(torque)
        self._bits = tuple([bool(b) for b in bits])

    def reading(self, now_s: float) -> DriveReading:
        rx = self.rx
        st = rx.stats
        stale = rx.is_stale(now_s)
        cached = self._cached
        if cached is not None and self._cached_frames == st.frames and cached.stale == stale:
            return cached  # no frame since: the same reading (see the module docstring)
        en, toff, at, oc, ot, enc, dc, tmo = self._bits
        self._cached_frames = st.frames
        self._cached = r = DriveReading(  # positionally: 3x cheaper than keywords for this many fields
            st.last_rx_s,  # t_s
            self._speed,  # speed_mps
            self._torque,  # torque_nm
            en,  # enabled
            toff,  # torque_off
            at,  # at_speed
            oc or ot or enc or dc or tmo,  # fault
            oc,  # fault_overcurrent
            ot,  # fault_overtemp
            enc,  # fault_encoder
            dc,  # fault_dc_link
            tmo,  # cmd_timeout
            not stale and not enc and not rx.counter_fault,  # valid
            stale,  # stale
            rx.counter_jump,  # counter_error
            rx.counter_fault,  # counter_fault
            st.frames,  # frames
            st.rejected,  # errors
            st.counter_errors,  # counter_errors
        )
        return r
