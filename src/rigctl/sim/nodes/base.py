"""What every simulated node shares: its DBC messages on their cycle times, the rolling counter, the heartbeat,
the watch on RIGCTL's heartbeat, and the hooks the fault injector pulls (silence, freeze, noise, spike, reboot).

Schedules count whole model frames (``k``, of ``sim.frame_s``), not float seconds, so a message due every 2
frames is due every 2 frames after an hour too, and two runs agree to the bit. A node never sees the bus:
:meth:`SimNode.collect_due` appends the frames due at this instant and the plant sends them in CAN-ID order
(arbitration), so the frame stream is deterministic.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import can
import cantools.database

from rigctl.can.codec import FrameEncoder
from rigctl.can.dbc import COUNTER_SIGNAL
from rigctl.can.limits import frames_per_cycle, start_delay_frames
from rigctl.sim.bus import _FAST_NEW, plain_data_frame
from rigctl.sim.config import SimConfig

Signals = dict[str, float]

_Message = can.Message
_new = can.Message.__new__

STATE_BOOT, STATE_OK, STATE_DEGRADED, STATE_FAULT = 0, 1, 2, 3
ERR_FAULT, ERR_CMD_TIMEOUT, ERR_REBOOTED = 0x01, 0x02, 0x04
"""Heartbeat ``Errors`` bits every node uses: a status fault is set, RIGCTL lost, rebooted since power-up."""

_TWO_PI = 2.0 * math.pi
"""``random.TWOPI``."""
_NORMALS_BATCH = 16
"""Standard normals a node draws at once (a wheel encoder uses one per frame). Small, so that a refill costs
a cycle ~0.7k bytecodes, not the ~11k of 256 at once: those refills were the heaviest cycles of a run (the
cycle CPU's p99, bench/README.md session 13); the values are the same for any batch (``gauss``)."""

BOOT_STATE_S = 0.1
"""After a reboot a node reports State BOOT for this long (one heartbeat), then OK."""


@dataclass(slots=True)
class TxSchedule:
    """One message a node sends: its DBC definition, its cycle in frames, when it is next due, its counter."""

    message: cantools.database.Message
    period_k: int
    next_due_k: int
    encoder: FrameEncoder
    counter: int = 0
    counter_max: int = 15
    frozen: Signals | None = None
    last: Signals | None = None
    is_heartbeat: bool = False
    frame_id: int = 0
    extended: bool = False
    length: int = 8
    clamps: list[tuple[str, float, float]] = field(default_factory=list)
    """(signal, min, max) of the multi-bit signals a node must saturate (bits and the counter cannot leave
    their range; signals a node wraps itself are left out)."""
    encode: Callable[[Mapping[str, float]], bytes] = field(init=False, repr=False)
    """``encoder.encode``, bound once."""

    def __post_init__(self) -> None:
        self.encode = self.encoder.encode


@dataclass
class NodeContext:
    """What every node is built from: the DBC, the realism settings, the seed, rig geometry it needs."""

    dbc: cantools.database.Database
    sim: SimConfig
    seed: int
    roller_radius_m: float
    wheel_radius_m: float
    drive_load_inertia_kgm2: float = 0.0
    """What the drive accelerates, on the roller shaft: roller, flywheel, gearbox and motor, and the wheelset
    through the contact (the drive's commissioning measures it); 0 = unknown (no acceleration feedforward)."""
    valve_time_constant_s: float = 0.0
    valve_dead_time_s: float = 0.0
    valve_exhaust_time_constant_s: float = 0.0
    """The healthy valve's own dynamics (after the realism's overrides, before any injected fault): what the
    valve board's tracking diagnosis expects the pressure to do; 0 = judge against the raw set-point."""


def signal_clamps(
    message: cantools.database.Message, exclude: frozenset[str]
) -> list[tuple[str, float, float]]:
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
    self_limited: frozenset[str] = frozenset()
    """Signals the node keeps in range itself (wrapped counts): not saturated."""

    def __init__(self, ctx: NodeContext) -> None:
        self.ctx = ctx
        self.frame_s = ctx.sim.frame_s
        self.rng = random.Random(f"{ctx.seed}:{self.dbc_name}")
        """The node's own random stream. After construction draw from it only through :meth:`gauss`."""
        self._normals: list[float] = []
        """Standard normals drawn ahead from ``rng`` in order, popped from the end (see :meth:`gauss`)."""
        self.heartbeat_name = f"HB_{self.dbc_name}"
        self.tx: list[TxSchedule] = []
        exclude = self.self_limited | {"State", "Errors", "UptimeS"}
        for message in sorted(ctx.dbc.messages, key=lambda m: m.frame_id):
            if self.dbc_name not in message.senders or not message.cycle_time:
                continue
            counter_sig = next((s for s in message.signals if s.name == COUNTER_SIGNAL), None)
            cmax = int(counter_sig.maximum) if counter_sig is not None and counter_sig.maximum else 15
            pk = frames_per_cycle(message, self.frame_s)
            dk = start_delay_frames(message, self.frame_s)
            self.tx.append(
                TxSchedule(
                    message,
                    pk,
                    dk or pk,  # the first frame at the start delay, or one cycle in (the phase of the cycle)
                    encoder=FrameEncoder(message),
                    counter_max=cmax,
                    is_heartbeat=message.name == self.heartbeat_name,
                    frame_id=message.frame_id,
                    extended=message.is_extended_frame,
                    length=message.length,
                    clamps=signal_clamps(message, exclude),
                )
            )
        self.next_due_k = min((tx.next_due_k for tx in self.tx), default=1 << 62)
        """Earliest frame at which any of this node's messages is due (the plant skips the node until then)."""
        self.boot_t_s = 0.0
        self.rebooted = False
        self.silent_until_k: int | None = None
        """While set (and not reached), the node sends nothing: it is booting after a reboot."""
        self.silent = False
        """Set by a dropout fault: the node sends nothing."""
        self.noise_amplitude = 0.0
        self.spike_amplitude = 0.0
        self.rigctl_hb_last_s: float | None = None
        self.hb_timeout_s = ctx.sim.timing.heartbeat_timeout_s
        """``sim.timing.heartbeat_timeout_s`` (the config is frozen), read several times per frame."""
        self._hb_limit_s = self.hb_timeout_s + 1e-9
        self._postprocess = None if type(self).postprocess is SimNode.postprocess else self.postprocess
        """The node's ``postprocess`` if it has one (the base's does nothing: not called per frame)."""
        plain = self._postprocess is None and type(self).final_signals is SimNode.final_signals
        self._final_signals = self.signals if plain else self.final_signals
        """``final_signals``, or ``signals`` itself where that is the same (no call in between)."""
        self.rigctl_state = 0
        self.rigctl_estop_request = False

    # ---- noise -------------------------------------------------------------------------------------------
    def gauss(self, sigma: float) -> float:
        """``rng.gauss(0.0, sigma)``, the same value: the standard normals are drawn in batches of
        ``_NORMALS_BATCH`` with ``rng.gauss(0.0, 1.0)`` (one warm loop instead of a cold Python call per
        frame) and scaled here as ``gauss`` scales them (``mu + z * sigma``). Equal because ``gauss(0, 1)``
        returns ``0.0 + z * 1.0``, which is ``z`` up to the sign of a zero, which ``0.0 + z * sigma`` drops
        anyway, and because every draw from ``rng`` after construction goes through here, in order."""
        normals = self._normals
        if not normals:
            self._draw_normals(normals)
        return 0.0 + normals.pop() * sigma

    def _draw_normals(self, normals: list[float]) -> None:
        """``_NORMALS_BATCH`` values of ``rng.gauss(0.0, 1.0)`` into ``normals``, last first: CPython's
        ``Random.gauss`` (Box–Muller, the pair's second value kept in ``rng.gauss_next``) written out, so a pair
        of draws is one loop step, not two Python calls (``tests/sim/test_sim_speedups.py`` holds the values
        to ``Random.gauss``'s, a pending ``gauss_next`` included)."""
        rng: Any = self.rng  # ``gauss_next`` is CPython's, not in the typeshed stub
        rand = rng.random
        out: list[float] = []
        z = rng.gauss_next
        rng.gauss_next = None
        if z is not None:
            out.append(0.0 + z * 1.0)
        n = _NORMALS_BATCH
        while len(out) < n:
            x2pi = rand() * _TWO_PI
            g2rad = math.sqrt(-2.0 * math.log(1.0 - rand()))
            out.append(0.0 + math.cos(x2pi) * g2rad * 1.0)
            second = math.sin(x2pi) * g2rad
            if len(out) < n:
                out.append(0.0 + second * 1.0)
            else:
                rng.gauss_next = second
        out.reverse()
        normals.extend(out)

    # ---- RIGCTL watch -------------------------------------------------------------------------------------
    def on_rigctl_heartbeat(self, signals: Signals, t_s: float) -> None:
        if t_s < self.boot_t_s:
            return  # rebooting: not listening
        self.rigctl_hb_last_s = t_s
        self.rigctl_state = int(signals.get("State", 0))
        self.rigctl_estop_request = bool(signals.get("EstopRequest", 0))

    def rigctl_alive(self, t_s: float) -> bool:
        """RIGCTL's heartbeat seen within the timeout. Never seen counts as lost: a node waits for a controller."""
        last = self.rigctl_hb_last_s
        return last is not None and t_s - last <= self._hb_limit_s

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
        """Noise standard deviation / spike offset when the scenario does not give one (scenario units)."""
        return 0.0

    amplitude_scale: float = 1.0
    """Main-signal units per scenario ``amplitude`` unit (the force beam's amplitude is in N, its signal in
    ADC counts)."""

    def state_and_errors(self, t_s: float) -> tuple[int, int]:
        """Heartbeat State and Errors bits."""
        errors = ERR_REBOOTED if self.rebooted else 0
        if not self.rigctl_alive(t_s):
            errors |= ERR_CMD_TIMEOUT
        state = STATE_BOOT if self.rebooted and t_s - self.boot_t_s < BOOT_STATE_S else STATE_OK
        return state, errors

    def postprocess(self, tx: TxSchedule, values: Signals) -> None:
        """Last touch before saturation (an encoder wraps its count). Default: nothing."""

    def final_signals(self, tx: TxSchedule, t_s: float, truth: Any) -> Signals:
        """:meth:`signals` then :meth:`postprocess`: what an undisturbed frame carries before saturation. A node
        may compute it in one go (the encoders, the force beam: one call less per frame); it must equal
        ``signals`` followed by ``postprocess`` (tests/sim/test_sim_speedups.py checks it)."""
        values = self.signals(tx, t_s, truth)
        if self._postprocess is not None:
            self._postprocess(tx, values)
        return values

    def refresh_frozen(self, tx: TxSchedule, values: Signals, t_s: float, truth: Any) -> None:
        """Signals that keep changing while the value is frozen (an encoder's latch timestamp). Default: none."""

    def on_reboot(self, t_s: float) -> None:
        """Node-specific state lost on a reboot (encoder position, filters, commands...). A node neither
        sends nor listens until ``boot_t_s``."""

    # ---- fault hooks ----------------------------------------------------------------------------------------
    def freeze(self) -> None:
        """Keep sending (counter rolling) the values of the last frame of each data message."""
        for tx in self.tx:
            if tx.message.name != self.heartbeat_name and tx.last is not None:
                tx.frozen = dict(tx.last)

    def unfreeze(self) -> None:
        for tx in self.tx:
            tx.frozen = None

    def reboot(self, k: int, boot_time_s: float) -> None:
        """Power cycle at frame ``k``: silent for ``boot_time_s``, then counters, uptime, node state from zero."""
        boot_k = k + max(1, round(boot_time_s / self.frame_s))
        self.silent_until_k = boot_k
        self.boot_t_s = boot_k * self.frame_s
        self.rebooted = True
        for tx in self.tx:
            tx.counter = 0
            tx.frozen = None
            tx.last = None
            tx.next_due_k = boot_k
        self.next_due_k = boot_k
        self.rigctl_hb_last_s = None  # no memory of the controller across a reboot
        self.on_reboot(self.boot_t_s)

    def send_now(self, message_name: str, k: int) -> None:
        """Make ``message_name`` due at frame ``k`` (an event-triggered send)."""
        for tx in self.tx:
            if tx.message.name == message_name:
                tx.next_due_k = min(tx.next_due_k, k)
        self.next_due_k = min(self.next_due_k, k)

    # ---- publishing -----------------------------------------------------------------------------------------
    def _heartbeat(self, t_s: float) -> Signals:
        state, errors = self.state_and_errors(t_s)
        return {"State": state, "Errors": errors, "UptimeS": int(max(0.0, t_s - self.boot_t_s)) % 65536}

    def _disturb(self, tx: TxSchedule, values: Signals) -> None:
        """A noise burst's or a spike's offset on the message's main signal (a spike acts on one frame)."""
        main = self.main_signal(tx.message.name)
        if main is not None:
            if self.noise_amplitude > 0.0:
                values[main] += self.gauss(self.noise_amplitude)
            if self.spike_amplitude != 0.0:
                values[main] += self.spike_amplitude
                self.spike_amplitude = 0.0

    def _finish(self, tx: TxSchedule, values: Signals) -> Signals:
        """Apply noise/spike to the main signal and saturate the signals at their DBC limits (what
        :meth:`collect_due` does, inlined, to a live data message)."""
        if self.noise_amplitude > 0.0 or self.spike_amplitude != 0.0:
            self._disturb(tx, values)
        self.postprocess(tx, values)
        for name, lo, hi in tx.clamps:
            v = values[name]
            if v < lo:
                values[name] = lo
            elif v > hi:
                values[name] = hi
        return values

    def collect_due(self, k: int, truth: Any, out: list[can.Message]) -> None:
        """Append the frame of each message due at frame ``k``; advance schedules and counters.

        The common case (a live data message) is :meth:`_finish` inlined, the hooks a node does not override
        skipped: this runs ~3 times per model frame, with the caches cold from the control loop's cycle."""
        if self.next_due_k > k:
            return
        t_s = k * self.frame_s
        silent_until = self.silent_until_k
        booting = False
        if silent_until is not None:
            booting = k < silent_until
            if not booting:
                self.silent_until_k = None
        mute = booting or self.silent
        post = self._postprocess
        next_due = 1 << 62
        for tx in self.tx:
            due = tx.next_due_k
            if due > k:
                if due < next_due:
                    next_due = due
                continue
            tx.next_due_k = due = k + tx.period_k
            if due < next_due:
                next_due = due
            if mute:
                continue
            if tx.is_heartbeat:
                values = self._heartbeat(t_s)
            elif tx.frozen is not None:
                values = dict(tx.frozen)
                self.refresh_frozen(tx, values, t_s, truth)
                if post is not None:
                    post(tx, values)
            else:
                if self.noise_amplitude > 0.0 or self.spike_amplitude != 0.0:
                    values = self.signals(tx, t_s, truth)
                    self._disturb(tx, values)
                    if post is not None:
                        post(tx, values)
                else:
                    values = self._final_signals(tx, t_s, truth)
                for name, lo, hi in tx.clamps:
                    v = values[name]
                    if v < lo:
                        values[name] = lo
                    elif v > hi:
                        values[name] = hi
                tx.last = (
                    values  # what was sent last: a frozen sensor repeats it (signals() builds a new dict)
                )
            c = tx.counter
            values[COUNTER_SIGNAL] = c
            tx.counter = c + 1 if c < tx.counter_max else 0
            data = tx.encode(values)
            fid = tx.frame_id
            if _FAST_NEW:  # rigctl.sim.bus.plain_data_frame, inlined
                m = _new(_Message)
                m.timestamp = t_s
                m.arbitration_id = fid
                m.is_extended_id = tx.extended
                m.is_remote_frame = False
                m.is_error_frame = False
                m.channel = None
                m.dlc = tx.length
                m.data = bytearray(data)
                m.is_fd = False
                m.is_rx = True
                m.bitrate_switch = False
                m.error_state_indicator = False
            else:
                m = plain_data_frame(t_s, fid, data, tx.length, tx.extended)
            out.append(m)
        self.next_due_k = next_due
