"""Safety chain and heartbeats: the e-stop state (``SAFETY_ESTOP``), every node's ``HB_<node>``, and
rigctl's own ``RIGCTL_HEARTBEAT`` (its state and an e-stop request), by which nodes detect a dead controller.

The latch protocol: SAFETY latches on any cause and stays latched until rigctl sends ``RIGCTL_ESTOP_RESET``
(:meth:`Safety.reset_frame`, ``RigHardware.request_estop_reset``) and SAFETY accepts it — every cause gone
and the roller at rest by its own standstill monitor; a refused reset shows as ``reset_refused``. While
latched the chain's own exhaust valve dumps the caliper (``exhaust_open``), whatever the proportional valve
does.

``reading`` runs every cycle but its content changes rarely (SAFETY_ESTOP every 10 ms, heartbeats every
100 ms): it returns the previous :class:`SafetyReading` object until a frame comes or a staleness flips, so
treat readings (and their dicts) as read-only. The heartbeats' staleness is re-judged only when one could have
flipped: after a heartbeat frame, a stale-floor change, or once the earliest fresh one reaches its limit.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from operator import itemgetter

import can
from cantools.database.can import Database

from rigctl.can.dbc import (
    HEARTBEAT_NODES,
    RIGCTL_ESTOP_RESET,
    RIGCTL_HEARTBEAT,
    SAFETY_ESTOP,
    heartbeat_message,
)
from rigctl.can.limits import DEFAULT_STALE_FACTOR
from rigctl.can.tx import TxChannel
from rigctl.can.validate import RxChannel
from rigctl.drivers.device import FrameHandler


class ControllerState(enum.IntEnum):
    """rigctl's state as its heartbeat says it (RIGCTL_HEARTBEAT.State, the DBC's VAL_ table)."""

    IDLE = 0
    PREFLIGHT = 1
    SPINUP = 2
    SETTLE = 3
    BRAKING = 4
    RELEASE = 5
    DONE = 6
    SAFE = 7
    CALIBRATING = 8


class NodeState(enum.IntEnum):
    """A node's state in its HB_<node> heartbeat."""

    BOOT = 0
    OK = 1
    DEGRADED = 2
    FAULT = 3


class ControllerError(enum.IntFlag):
    """RIGCTL_HEARTBEAT.Errors bits."""

    NONE = 0
    LOOP_OVERRUN = 1
    BUS_FAULT = 2
    INPUT_STALE = 4
    IMPLAUSIBLE_INPUT = 8


@dataclass(frozen=True, slots=True)
class EstopSources:
    button: bool = False
    guard: bool = False
    rigctl: bool = False
    watchdog: bool = False


@dataclass(slots=True)
class SafetyReading:
    t_s: float
    estop: bool
    """E-stop latched by the safety chain (last known value; see ``valid``/``stale``)."""
    sources: EstopSources
    valid: bool
    stale: bool
    heartbeats: dict[str, bool] = field(default_factory=dict)
    """Node → alive (heartbeat accepted within stale_factor × its cycle time)."""
    node_states: dict[str, int] = field(default_factory=dict)
    node_errors: dict[str, int] = field(default_factory=dict)
    counter_errors: int = 0
    errors: int = 0
    counter_fault: bool = False
    """Counters enforced on SAFETY_ESTOP or any node heartbeat (``RxChannel.counter_fault``): a frozen or a
    second sender (a rogue node hiding the e-stop); the reading is not ``valid`` while it holds."""
    exhaust_open: bool = False
    """SAFETY_ESTOP.ExhaustOpen: the chain's exhaust valve dumps the caliper (while the e-stop is latched)."""
    reset_refused: bool = False
    """SAFETY_ESTOP.ResetRefused: the last reset request was refused (a cause present or the rig moving)."""

    @property
    def all_alive(self) -> bool:
        return all(self.heartbeats.values())


class Safety:
    def __init__(self, db: Database, *, stale_factor: float = DEFAULT_STALE_FACTOR) -> None:
        self.rx = RxChannel(db.get_message_by_name(SAFETY_ESTOP), stale_factor=stale_factor)
        self._pick = itemgetter(
            *self.rx.indices(
                "EstopActive",
                "SrcButton",
                "SrcGuard",
                "SrcRigctl",
                "SrcWatchdog",
                "ExhaustOpen",
                "ResetRefused",
            )
        )
        self.tx = TxChannel(db.get_message_by_name(RIGCTL_HEARTBEAT))
        self.reset_tx = TxChannel(db.get_message_by_name(RIGCTL_ESTOP_RESET))
        """The latch reset request: an event message (sent by :meth:`reset_frame` only)."""
        self.hb = {
            node: RxChannel(db.get_message_by_name(heartbeat_message(node)), stale_factor=stale_factor)
            for node in HEARTBEAT_NODES
        }
        self.hb_by_id = {ch.frame_id: (node, ch) for node, ch in self.hb.items()}
        self._hb_pick = {ch.frame_id: itemgetter(*ch.indices("State", "Errors")) for ch in self.hb.values()}
        self._hb_nodes = tuple(self.hb)
        self._hb_channels = tuple(self.hb.values())
        self._version = 0
        """Frames handled (accepted or not): what every field of the reading but the staleness depends on."""
        self._hb_version = 0
        """Heartbeat frames handled (accepted or not): what the heartbeats' part of the reading depends on
        (SAFETY_ESTOP, every 10 ms, leaves it alone)."""
        self._hb_part: tuple[dict[str, int], dict[str, int], int, int, bool] | None = None
        self._hb_part_version = -1
        self._hb_dict: dict[str, bool] = {}
        self._hb_dict_alive: tuple[bool, ...] | None = None
        self._cached: SafetyReading | None = None
        self._cached_version = -1
        self._alive: tuple[bool, ...] = ()
        self._alive_version = -1
        self._all_alive = False
        self._alive_epoch = -1
        self._alive_from_s = math.inf
        self._alive_until_s = -math.inf
        self._cached_alive: tuple[bool, ...] | None = None
        self._estop = False
        self._estop_asserted = False
        """An e-stop-asserting SAFETY_ESTOP arrived since the last reading: later frames of the same read
        cannot clear it (every asserted frame is seen, not only the last one)."""
        self._exhaust_open = False
        self._reset_refused = False
        self._sources = EstopSources()
        self._sources_key = (False, False, False, False)
        """``_sources``' fields: a frame with the same sources keeps the object (a frozen build is ~4.5k
        instructions)."""
        self._states = dict.fromkeys(HEARTBEAT_NODES, int(NodeState.BOOT))
        self._errors = dict.fromkeys(HEARTBEAT_NODES, 0)
        self.last_sent: tuple[int, bool] = (int(ControllerState.IDLE), False)

    def routes(self) -> Mapping[int, FrameHandler]:
        """SAFETY_ESTOP to :meth:`handle`, every node heartbeat to :meth:`handle_heartbeat`."""
        out: dict[int, FrameHandler] = {self.rx.frame_id: self.handle}
        out.update(dict.fromkeys(self.hb_by_id, self.handle_heartbeat))
        return out

    def rx_channels(self) -> Sequence[RxChannel]:
        """SAFETY_ESTOP's channel, then the node heartbeats' by node name."""
        return (self.rx, *(self.hb[node] for node in sorted(self.hb)))

    def handle(self, msg: can.Message, now_s: float) -> None:
        self._version += 1
        v = self.rx.accept_fast(msg, now_s)
        if v is None:
            return
        active, button, guard, rigctl, watchdog, exhaust, refused = self._pick(v)
        if self._estop_asserted and not active:
            # an earlier frame of this same read asserted the e-stop: a later "no e-stop" (a second sender
            # interleaving, or the chain's own release) must not hide it before rigctl has seen it once
            return
        self._estop_asserted = bool(active)
        self._estop = bool(active)
        self._exhaust_open = bool(exhaust)
        self._reset_refused = bool(refused)
        key = (bool(button), bool(guard), bool(rigctl), bool(watchdog))
        if key != self._sources_key:  # frozen, so the last one serves while the sources stay (every 10 ms)
            self._sources_key = key
            self._sources = EstopSources(*key)

    def handle_heartbeat(self, msg: can.Message, now_s: float) -> None:
        node, ch = self.hb_by_id[msg.arbitration_id]
        self._version += 1
        self._hb_version += 1
        v = ch.accept_fast(msg, now_s)
        if v is None:
            return
        state, errors = self._hb_pick[msg.arbitration_id](v)
        self._states[node] = int(state)
        self._errors[node] = int(errors)

    def frame(self, state: int, estop_request: bool, errors: int, now_s: float) -> can.Message:
        tx = self.tx
        tx.set("State", int(state))
        tx.values["EstopRequest"] = 1 if estop_request else 0
        tx.set("Errors", int(errors) & 0xFF)
        self.last_sent = (int(state), bool(estop_request))
        return tx.build(now_s)

    def reset_frame(self, now_s: float) -> can.Message:
        """A ``RIGCTL_ESTOP_RESET`` request (its counter advances when the caller marks it sent). Send it only
        when the run ended at rest and the operator confirmed: SAFETY refuses it otherwise."""
        self.reset_tx.values["Reset"] = 1
        return self.reset_tx.build(now_s)

    def _heartbeats_alive(self, now_s: float) -> tuple[bool, ...]:
        """Per node (``self.hb`` order): heartbeat fresh at ``now_s``. Judged with ``RxChannel.is_stale``
        (which counts the stale events) whenever a flip is possible; in between the last judgement stands:
        without a frame a stale channel stays stale as time goes on, and a fresh one stays fresh until its
        last frame + its limit (a microsecond's margin keeps that exact under float rounding). Only a heartbeat
        frame can make a stale channel fresh: while every channel was fresh at the last judgement, a frame only
        moves a limit later, so the judgement stands until the earliest limit then (never past it)."""
        if (
            (self._alive_version == self._hb_version or self._all_alive)
            and self._alive_epoch == RxChannel.stale_epoch
            and self._alive_from_s <= now_s < self._alive_until_s
        ):
            return self._alive
        alive = tuple([not ch.is_stale(now_s) for ch in self._hb_channels])
        until = math.inf
        for ch, ok in zip(self._hb_channels, alive, strict=True):
            if ok:
                until = min(until, ch.stats.last_rx_s + ch.stale_after_s - 1e-6)
        self._alive = alive
        self._all_alive = all(alive)
        self._alive_version = self._hb_version
        self._alive_epoch = RxChannel.stale_epoch
        self._alive_from_s = now_s
        self._alive_until_s = until
        return alive

    def reading(self, now_s: float) -> SafetyReading:
        self._estop_asserted = (
            False  # the frames of the next read start afresh (this reading carries any e-stop)
        )
        rx = self.rx
        stale = rx.is_stale(now_s)
        alive = self._heartbeats_alive(now_s)
        cached = self._cached
        if (
            cached is not None
            and self._cached_version == self._version
            and cached.stale == stale
            and self._cached_alive == alive
        ):
            return cached
        self._cached_version = self._version
        self._cached_alive = alive
        # The heartbeats' part changes with their frames only (SAFETY_ESTOP comes every 10 ms, a heartbeat
        # every 100 ms): kept by ``_hb_version``, and the alive map by ``alive``. Readings share these dicts
        # (readings are read-only, see drivers/hardware.py).
        part = self._hb_part
        if part is None or self._hb_part_version != self._hb_version:
            chans = self._hb_channels
            part = self._hb_part = (
                dict(self._states),
                dict(self._errors),
                sum(ch.stats.counter_errors for ch in chans),
                sum(ch.stats.rejected for ch in chans),
                any(ch.counter_fault for ch in chans),
            )
            self._hb_part_version = self._hb_version
        if self._hb_dict_alive != alive:
            self._hb_dict = dict(zip(self._hb_nodes, alive, strict=True))
            self._hb_dict_alive = alive
        states, errors, hb_counter_errors, hb_rejected, hb_counter_fault = part
        st = rx.stats
        self._cached = r = SafetyReading(  # positionally: 3x cheaper than keywords for this many fields
            st.last_rx_s,  # t_s
            self._estop,  # estop
            self._sources,  # sources
            not stale and not rx.counter_fault,  # valid
            stale,  # stale
            self._hb_dict,  # heartbeats
            states,  # node_states
            errors,  # node_errors
            st.counter_errors + hb_counter_errors,  # counter_errors
            st.rejected + hb_rejected,  # errors
            rx.counter_fault or hb_counter_fault,  # counter_fault
            self._exhaust_open,  # exhaust_open
            self._reset_refused,  # reset_refused
        )
        return r
