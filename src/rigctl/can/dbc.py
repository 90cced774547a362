"""The CAN contract (``drivers/rig.dbc``): loading, the names code relies on, and the bus-load budget.

The DBC is the single source of truth for IDs, layouts, cycle times and physical limits; code refers to
messages by the names below, so a renamed message fails loudly at start-up rather than silently at run time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cantools
from cantools.database.can import Database, Message

from rigctl.base.errors import ConfigError
from rigctl.base.paths import dbc_path

# Message names of the contract (drivers/rig.dbc).
SAFETY_ESTOP = "SAFETY_ESTOP"
RIGCTL_HEARTBEAT = "RIGCTL_HEARTBEAT"
RIGCTL_ESTOP_RESET = "RIGCTL_ESTOP_RESET"
VALVE_CMD = "VALVE_CMD"
DRIVE_CMD = "DRIVE_CMD"
WHEEL_ENC = "WHEEL_ENC"
FORCE_BEAM = "FORCE_BEAM"
ROLLER_ENC = "ROLLER_ENC"
VALVE_STATUS = "VALVE_STATUS"
DRIVE_STATUS = "DRIVE_STATUS"
RIGCTL_NODE = "RIGCTL"
"""rigctl's own node (``BU_``): the sender of the commands and of RIGCTL_HEARTBEAT."""
NODES = ("RIGCTL", "WHEEL_ENC", "ROLLER_ENC", "FORCE_BEAM", "VALVE", "DRIVE", "SAFETY", "WSP_ECU")
"""Every node (BU_) of the contract."""
HEARTBEAT_NODES = ("WHEEL_ENC", "ROLLER_ENC", "FORCE_BEAM", "VALVE", "DRIVE", "SAFETY")
"""Nodes that send a ``HB_<node>`` heartbeat (RIGCTL's own is ``RIGCTL_HEARTBEAT``)."""
COUNTER_SIGNAL = "Counter"
"""Every message carries a 4-bit rolling counter of this name."""
COUNTER_MODULO = 16


def heartbeat_message(node: str) -> str:
    return f"HB_{node}"


@lru_cache(maxsize=8)
def _load(path: str) -> Database:
    try:
        db = cantools.database.load_file(path, database_format="dbc", strict=True)
    except FileNotFoundError:
        raise ConfigError(f"{path}: DBC file not found") from None
    except Exception as exc:  # cantools raises several parser error types
        raise ConfigError(f"{path}: not a valid DBC: {exc}") from None
    assert isinstance(db, Database)
    return db


def load_dbc(path: str | Path | None = None) -> Database:
    """The parsed contract, cached per path (default ``rigctl.base.paths.dbc_path()``). Treat it as read-only."""
    return _load(str(Path(path) if path is not None else dbc_path()))


def cycle_time_s(message: Message) -> float:
    """The message's ``GenMsgCycleTime`` in seconds (every message of the contract has one)."""
    if not message.cycle_time:
        raise ConfigError(f"DBC message {message.name} has no GenMsgCycleTime")
    return float(message.cycle_time) / 1000.0


START_DELAY_ATTRIBUTE = "GenMsgStartDelayTime"
"""The message attribute (ms, Vector's name) of a cyclic message's phase: its first frame goes out this long
after the sender starts, then one every cycle. Absent: 0 (the phase of the cycle itself)."""


def start_delay_s(message: Message) -> float:
    """The message's ``GenMsgStartDelayTime`` in seconds (0 where the DBC gives none)."""
    attrs = message.dbc.attributes if message.dbc is not None else {}
    attr = attrs.get(START_DELAY_ATTRIBUTE)
    return float(attr.value) / 1000.0 if attr is not None else 0.0


def counts_per_rev(db: Database, message_name: str) -> int:
    """Encoder resolution from the message's ``EncCountsPerRev`` attribute (WHEEL_ENC, ROLLER_ENC)."""
    msg = db.get_message_by_name(message_name)
    attrs = msg.dbc.attributes if msg.dbc is not None else {}
    if "EncCountsPerRev" not in attrs or int(attrs["EncCountsPerRev"].value) <= 0:
        raise ConfigError(f"DBC message {message_name} has no EncCountsPerRev attribute")
    return int(attrs["EncCountsPerRev"].value)


def value_choices(db: Database, message_name: str, signal_name: str) -> dict[int, str]:
    """The VAL_ table of a signal as ``{raw value: name}`` (e.g. RIGCTL_HEARTBEAT.State)."""
    sig = db.get_message_by_name(message_name).get_signal_by_name(signal_name)
    return {int(k): str(v) for k, v in (sig.choices or {}).items()}


def frame_bits_worst_case(dlc: int, *, extended: bool = False) -> int:
    """Bits on the wire of one classic CAN data frame with worst-case bit stuffing, interframe space included.

    Davis, Burns, Bril, Lukkien (2007): ``8n + g + 13 + floor((g + 8n - 1) / 4)`` with g = 34 (11-bit ID)
    or 54 (29-bit ID); for 11-bit IDs that is ``8n + 47 + floor((34 + 8n - 1) / 4)`` — 135 bits at n = 8.
    """
    g = 54 if extended else 34
    return 8 * dlc + g + 13 + (g + 8 * dlc - 1) // 4


@dataclass(frozen=True, slots=True)
class MessageLoad:
    name: str
    frame_id: int
    sender: str
    dlc: int
    cycle_ms: float
    bits: int
    load: float
    """Fraction of the bus this message takes (0..1)."""


@dataclass(frozen=True, slots=True)
class BusLoad:
    bitrate: int
    messages: tuple[MessageLoad, ...]

    @property
    def total(self) -> float:
        return math.fsum(m.load for m in self.messages)


def bus_load(db: Database, bitrate: int = 1_000_000) -> BusLoad:
    """Worst-case-stuffed bus load of every message at its GenMsgCycleTime (the docs/can.md table)."""
    rows = []
    for m in sorted(db.messages, key=lambda m: m.frame_id):
        bits = frame_bits_worst_case(m.length, extended=m.is_extended_frame)
        cyc = cycle_time_s(m)
        rows.append(
            MessageLoad(
                name=m.name,
                frame_id=m.frame_id,
                sender=",".join(m.senders),
                dlc=m.length,
                cycle_ms=cyc * 1000.0,
                bits=bits,
                load=bits / cyc / bitrate,
            )
        )
    return BusLoad(bitrate=bitrate, messages=tuple(rows))
