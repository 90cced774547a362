"""What every simulated node shares: its DBC messages on their cycle times, the rolling counter, the heartbeat,
the watch on RIGCTL's heartbeat, and the hooks the fault injector pulls (silence, freeze, noise, spike, reboot).

A node never sees the bus object: :meth:`SimNode.collect_due` returns the frames due at this instant and the
plant sends them in CAN-ID order (arbitration), so the frame stream is deterministic.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field
from typing import Any

import can
import cantools.database

from rigctl.sim.config import SimConfig

Signals = dict[str, float]

COUNTER_SIGNAL = "Counter"
STATE_BOOT, STATE_OK, STATE_DEGRADED, STATE_FAULT = 0, 1, 2, 3
ERR_FAULT, ERR_CMD_TIMEOUT, ERR_REBOOTED = 0x01, 0x02, 0x04
"""Heartbeat ``Errors`` bits every node uses: a status fault is set, RIGCTL lost, rebooted since power-up."""

_BOOT_STATE_S = 0.1
"""After a reboot a node reports State BOOT for this long (one heartbeat), then OK."""


@dataclass
class TxSchedule:
    """One message a node sends: its DBC definition, its cycle, when it is next due, its rolling counter."""

    message: cantools.database.Message
    period_s: float
    next_due_s: float
    counter: int = 0
    frozen: Signals | None = None
    last: Signals | None = None
    counter_max: int = 15
    clamps: list[tuple[str, float, float]] = field(default_factory=list)
    """(signal, min, max) of the multi-bit signals a node must saturate (bits and the counter cannot leave
    their range; signals a node wraps itself are left out)."""


@dataclass
class NodeContext:
    """What every node is built from: the DBC, the realism settings, the seed, rig geometry it needs."""

    dbc: cantools.database.Database
    sim: SimConfig
    seed: int
    roller_radius_m: float
    wheel_radius_m: float


def signal_clamps(message: cantools.database.Message, exclude: frozenset[str]) -> list[tuple[str, float, float]]:
    """Physical limits of the signals that can leave them, so a node saturates as real firmware does."""
    out: list[tuple[str, float, float]] = []
    for sig in message.signals:
        if sig.length <= 1 or sig.name == COUNTER_SIGNAL or sig.name in exclude:
            continue
        lo = sig.minimum if sig.minimum is not None else -float("inf")
        hi = sig.maximum if sig.maximum is not None else float("inf")
        out.append((sig.name, float(lo), float(hi)))
    return out


class SimNode:
    """Base of one simulated DBC node. Subclasses fill :meth:`signals` for their data messages."""

    dbc_name: str = ""
    """The node's name in the DBC (``BU_``)."""
    target: str = ""
    """The node's name as a scenario fault ``target``."""
    self_limited: frozenset[str] = frozenset({"State", "Errors"})
    """Signals the node keeps in range itself (wrapped counts, heartbeat fields): not saturated."""

    def __init__(self, ctx: NodeContext) -> None:
        self.ctx = ctx
        self.rng = random.Random(f"{ctx.seed}:{self.dbc_name}")
        self.tx: list[TxSchedule] = []
        for message in sorted(ctx.dbc.messages, key=lambda m: m.frame_id):
            if self.dbc_name in message.senders:
                period_s = (message.cycle_time or 0) / 1000.0
                if period_s <= 0:
                    continue
                counter_sig = next((s for s in message.signals if s.name == COUNTER_SIGNAL), None)
                cmax = int(counter_sig.maximum) if counter_sig is not None and counter_sig.maximum else 15
                self.tx.append(
                    TxSchedule(
                        message,
                        period_s,
                        period_s,
                        counter_max=cmax,
                        clamps=signal_clamps(message, self.self_limited | {"UptimeS"}),
                    )
                )
        self.heartbeat_name = f"HB_{self.dbc_name}"
        self.next_due_s = min((tx.next_due_s for tx in self.tx), default=float("inf"))
        """Earliest time any of this node's messages is due (the plant skips the node until then)."""
        self.boot_t_s = 0.0
        self.rebooted = False
        self.silent_until_s: float | None = None
        """While set (and in the future), the node sends nothing (dropout, or booting after a reboot)."""
        self.silent = False
        self.frozen = False
        self.noise_amplitude = 0.0
        self.spike_amplitude = 0.0
        self.rigctl_hb_last_s: float | None = None
        self.rigctl_state = 0
        self.rigctl_estop_request = False

    # ---- RIGCTL watch -------------------------------------------------------------------------------------
    def on_rigctl_heartbeat(self, signals: Signals, t_s: float) -> None:
        self.rigctl_hb_last_s = t_s
        self.rigctl_state = int(signals.get("State", 0))
        self.rigctl_estop_request = bool(signals.get("EstopRequest", 0))

    def rigctl_alive(self, t_s: float) -> bool:
        """RIGCTL's heartbeat seen within the timeout. Never seen counts as lost: a node waits for a controller."""
        last = self.rigctl_hb_last_s
        return last is not None and t_s - last <= self.ctx.sim.timing.heartbeat_timeout_s

    def on_command(self, name: str, signals: Signals, t_s: float) -> None:
        """A frame addressed to this node (decoded). Default: nothing."""

    # ---- what subclasses provide ---------------------------------------------------------------------------
    def signals(self, tx: TxSchedule, t_s: float, truth: Any) -> Signals:
        """Physical values of a data message at ``t_s`` (without Counter). Heartbeats are handled here."""
        raise NotImplementedError

    def main_signal(self, message_name: str) -> str | None:
        """The signal noise bursts and spikes act on, for this message (None: the message is not a sensor)."""
        return None

    def default_amplitude(self, kind: str) -> float:
        """Noise standard deviation / spike offset when the scenario does not give one."""
        return 0.0

    def state_and_errors(self, t_s: float) -> tuple[int, int]:
        """Heartbeat State and Errors bits."""
        errors = ERR_REBOOTED if self.rebooted else 0
        if not self.rigctl_alive(t_s):
            errors |= ERR_CMD_TIMEOUT
        state = STATE_BOOT if self.rebooted and t_s - self.boot_t_s < _BOOT_STATE_S else STATE_OK
        return state, errors

    def postprocess(self, tx: TxSchedule, values: Signals) -> None:
        """Last touch before saturation (an encoder wraps its count). Default: nothing."""

    def on_reboot(self, t_s: float) -> None:
        """Node-specific state lost on a reboot (encoder position, filters...)."""

    # ---- fault hooks ----------------------------------------------------------------------------------------
    def freeze(self) -> None:
        self.frozen = True
        for tx in self.tx:
            if tx.message.name != self.heartbeat_name and tx.last is not None:
                tx.frozen = dict(tx.last)

    def unfreeze(self) -> None:
        self.frozen = False
        for tx in self.tx:
            tx.frozen = None

    def reboot(self, t_s: float, boot_time_s: float) -> None:
        """Power cycle: silent for ``boot_time_s``, then counters, uptime and node state restart from zero."""
        self.silent_until_s = t_s + boot_time_s
        self.boot_t_s = t_s + boot_time_s
        self.rebooted = True
        for tx in self.tx:
            tx.counter = 0
            tx.frozen = None
            tx.last = None
            tx.next_due_s = self.boot_t_s + tx.period_s
        self.next_due_s = min((tx.next_due_s for tx in self.tx), default=float("inf"))
        self.on_reboot(self.boot_t_s)

    # ---- publishing -----------------------------------------------------------------------------------------
    def _heartbeat(self, t_s: float) -> Signals:
        state, errors = self.state_and_errors(t_s)
        return {"State": state, "Errors": errors, "UptimeS": int(max(0.0, t_s - self.boot_t_s)) % 65536}

    def _finish(self, tx: TxSchedule, values: Signals) -> Signals:
        """Apply noise/spike to the main signal and saturate every signal at its DBC limits."""
        main = self.main_signal(tx.message.name)
        if main is not None:
            if self.noise_amplitude > 0.0:
                values[main] += self.rng.gauss(0.0, self.noise_amplitude)
            if self.spike_amplitude != 0.0:
                values[main] += self.spike_amplitude
                self.spike_amplitude = 0.0
        self.postprocess(tx, values)
        for name, lo, hi in tx.clamps:
            v = values[name]
            if v < lo:
                values[name] = lo
            elif v > hi:
                values[name] = hi
        return values

    def collect_due(self, t_s: float, truth: Any, out: list[tuple[int, can.Message]]) -> None:
        """Append (frame_id, frame) for each message due at ``t_s``; advance schedules and counters."""
        eps = 1e-9
        if self.next_due_s > t_s + eps:
            return
        try:
            self._collect(t_s, truth, out, eps)
        finally:
            self.next_due_s = min(tx.next_due_s for tx in self.tx)

    def _collect(self, t_s: float, truth: Any, out: list[tuple[int, can.Message]], eps: float) -> None:
        if self.silent_until_s is not None:
            if t_s < self.silent_until_s - eps:
                for tx in self.tx:
                    while tx.next_due_s <= t_s + eps:
                        tx.next_due_s += tx.period_s
                return
            self.silent_until_s = None
        for tx in self.tx:
            if tx.next_due_s > t_s + eps:
                continue
            while tx.next_due_s <= t_s + eps:
                tx.next_due_s += tx.period_s
            if self.silent:
                continue
            if tx.message.name == self.heartbeat_name:
                values = self._heartbeat(t_s)
            elif tx.frozen is not None:
                values = dict(tx.frozen)
                self.refresh_frozen(tx, values, t_s, truth)
                self.postprocess(tx, values)
            else:
                values = self.signals(tx, t_s, truth)
                tx.last = dict(values)
                values = self._finish(tx, values)
            values[COUNTER_SIGNAL] = tx.counter
            tx.counter = tx.counter + 1 if tx.counter < tx.counter_max else 0
            data = tx.message.encode(values, scaling=True, padding=False, strict=False)
            out.append(
                (
                    tx.message.frame_id,
                    can.Message(
                        timestamp=t_s,
                        arbitration_id=tx.message.frame_id,
                        is_extended_id=tx.message.is_extended_frame,
                        dlc=tx.message.length,
                        data=data,
                        check=False,
                    ),
                )
            )

    def refresh_frozen(self, tx: TxSchedule, values: Signals, t_s: float, truth: Any) -> None:
        """Signals that keep changing while the value is frozen (an encoder's latch timestamp). Default: none."""
