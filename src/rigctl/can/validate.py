"""Validation of every received frame against the contract: DLC, counter continuity, physical range, age.

cantools does not range-check on decode, so the limits of each signal (the DBC's ``[min|max]``) are checked
here; signals whose limits span their whole raw range (a 32-bit count) cannot be out of range and are skipped
so the per-frame cost stays about a microsecond (decode: :class:`~rigctl.can.codec.FrameDecoder`, cantools'
compiled layout without its dispatch). Nothing here raises on bad data: it is counted and the
frame is rejected, and the caller sees ``valid``/``stale`` flags.
"""

from __future__ import annotations

import math
import types
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar, cast

import can
from cantools.database.can import Message

from rigctl.base.errors import ConfigError
from rigctl.can.codec import FrameDecoder, straight_line_expressions
from rigctl.can.dbc import COUNTER_MODULO, COUNTER_SIGNAL, cycle_time_s
from rigctl.can.limits import DEFAULT_STALE_FACTOR

COUNTER_FAULT_RUN = 3
"""A wrong or repeated counter this many frames in a row is a counter fault (docs/can.md)."""
COUNTER_FAULT_WINDOW = (4, 16)
"""... and so are this many wrong or repeated counters among the last that many frames: a second sender on
the ID interleaving with the first (a rogue node copying the counters) alternates good and bad frames and
never makes a run of three. A lost frame or a node reboot is one bad counter, never a fault."""
COUNTER_REPEAT_WINDOW = 16
"""... and so are two *repeated* counters (the previous frame's value again) within this many frames. A lost
frame jumps forward and a reboot restarts at 0; only a second sender on the ID repeats counters. One whose
counters run one ahead of the node's is accepted and makes every one of the node's frames a repeat: bad,
good, bad, … — four bad took 40 ms of SAFETY_ESTOP, 30 cycles past its 25 ms allowance in the fault campaign
(`rogue_estop_clear`, 1 counter phase in 8); the second repeat comes 10 ms after the first."""
COUNTER_FAULT_CLEAR = 16
"""A counter fault clears after this many good counters in a row (a full counter cycle)."""
_HIST_MASK = (1 << COUNTER_FAULT_WINDOW[1]) - 1

AcceptFn = Callable[[can.Message, float], Sequence[float] | None]


@dataclass(slots=True)
class RxStats:
    """Counts of one received message since start."""

    frames: int = 0
    accepted: int = 0
    dlc_errors: int = 0
    counter_errors: int = 0
    """Frames whose counter was not previous + 1 (lost frames, a node reboot, or a repeated frame)."""
    repeated: int = 0
    """Frames with the same counter as the previous one: a frozen sender; rejected."""
    range_errors: int = 0
    decode_errors: int = 0
    stale_events: int = 0
    """Times the message went from fresh to stale."""
    counter_faults: int = 0
    """Times the counter fault was raised (see ``RxChannel.counter_fault``)."""
    last_rx_s: float = math.nan
    """Caller's clock at the last accepted frame."""
    last_error: str = ""

    @property
    def rejected(self) -> int:
        return self.dlc_errors + self.repeated + self.range_errors + self.decode_errors


def _ranged_signals(message: Message) -> tuple[tuple[int, str, float, float], ...]:
    """(index, name, min, max) of the signals whose DBC limits are narrower than what their bits can carry."""
    out = []
    for i, s in enumerate(message.signals):
        if s.minimum is None and s.maximum is None:
            continue
        lo = -math.inf if s.minimum is None else float(s.minimum)
        hi = math.inf if s.maximum is None else float(s.maximum)
        if s.is_signed:
            raw_lo, raw_hi = -(1 << (s.length - 1)), (1 << (s.length - 1)) - 1
        else:
            raw_lo, raw_hi = 0, (1 << s.length) - 1
        phys = sorted((raw_lo * s.scale + s.offset, raw_hi * s.scale + s.offset))
        if lo <= phys[0] and hi >= phys[1]:
            continue
        out.append((i, s.name, lo, hi))
    return tuple(out)


class RxChannel:
    """Validation state of one received message (one per DBC message the drivers consume)."""

    __slots__ = (
        "_bad_run",
        "_counter_hist",
        "_counter_idx",
        "_decode",
        "_last_counter",
        "_last_repeat",
        "_ranged",
        "_stale_after_s",
        "_was_stale",
        "accept_fast",
        "counter_fault",
        "counter_jump",
        "cycle_s",
        "frame_id",
        "length",
        "message",
        "name",
        "names",
        "stats",
    )

    stale_epoch: ClassVar[int] = 0
    """Bumped by every ``set_stale_floor``: whoever skips ``is_stale`` calls between frames (the heartbeat
    group of :class:`~rigctl.drivers.safety.Safety`) re-judges when it changes."""

    def __init__(self, message: Message, *, stale_factor: float = DEFAULT_STALE_FACTOR) -> None:
        self.message = message
        self.name = message.name
        self.frame_id = message.frame_id
        self.length = message.length
        self.cycle_s = cycle_time_s(message)
        self._stale_after_s = stale_factor * self.cycle_s
        self._ranged = _ranged_signals(message)
        decoder = FrameDecoder(message)
        # accept_values checks the length first, so the generated decoder (if this layout has one) is safe
        self._decode = decoder.values_fn or decoder.decode_values
        self.names = decoder.names
        """Signal names in DBC order: the order of :meth:`accept_values`."""
        self._counter_idx = self.names.index(COUNTER_SIGNAL) if COUNTER_SIGNAL in self.names else -1
        self._last_counter = -1
        self._was_stale = True
        self.counter_jump = False
        """True when the last accepted frame's counter was not previous + 1 (cleared by the next good one)."""
        self.counter_fault = False
        """Counters enforced: ``COUNTER_FAULT_RUN`` wrong or repeated counters in a row, or
        ``COUNTER_FAULT_WINDOW`` among the last frames; cleared by ``COUNTER_FAULT_CLEAR`` good ones in a row.
        The drivers' readings carry it (``counter_fault``) and are not ``valid`` while it holds."""
        self._bad_run = 0
        self._last_repeat = -COUNTER_REPEAT_WINDOW - 1
        """``stats.frames`` at the last repeated counter."""
        self._counter_hist = 0
        """Bit i set: the i-th newest frame had a wrong or repeated counter (the last 16 frames)."""
        self.stats = RxStats()
        self.accept_fast: AcceptFn = _fast_accept(self, decoder) or self.accept_values
        """:meth:`accept_values`, the drivers' per-frame call: for the contract's layout a function generated
        for this message that decodes inline and takes a good frame (right length, in range, the next
        counter after good ones) in one go, and hands anything else to ``accept_values`` itself."""

    @property
    def stale_after_s(self) -> float:
        return self._stale_after_s

    def set_stale_floor(self, floor_s: float) -> None:
        """Never stale sooner than ``floor_s`` (wall-clock runs on a non-RT OS; see SafetyConfig)."""
        self._stale_after_s = max(self._stale_after_s, floor_s)
        RxChannel.stale_epoch += 1

    def indices(self, *names: str) -> tuple[int, ...]:
        """Positions of ``names`` in :meth:`accept_values`' sequence (a missing name is a ConfigError)."""
        missing = [n for n in names if n not in self.names]
        if missing:
            raise ConfigError(f"DBC message {self.name} has no signal {', '.join(missing)}")
        return tuple(self.names.index(n) for n in names)

    def accept(self, msg: can.Message, now_s: float) -> dict[str, float] | None:
        """Decoded physical values of ``msg`` if it passes every check, else None (and the reason counted).
        The dict is cantools' (``Message.decode``): same values, same key order."""
        values = self.accept_values(msg, now_s)
        if values is None:
            return None
        return {name: v for name, v in zip(self.names, values, strict=True) if v is not None}

    def accept_values(self, msg: can.Message, now_s: float) -> Sequence[float] | None:
        """:meth:`accept` as a sequence in signal order (``names``; pick with :meth:`indices`): the drivers'
        per-frame path, without building a dict."""
        st = self.stats
        st.frames += 1
        data = msg.data
        length = self.length
        if msg.dlc != length or len(data) != length:
            st.dlc_errors += 1
            st.last_error = f"DLC {msg.dlc}, expected {length}"
            return None
        try:
            values = self._decode(data)
        except Exception as exc:  # a corrupt frame must never raise into the loop
            st.decode_errors += 1
            st.last_error = f"decode: {exc}"
            return None
        for i, name, lo, hi in self._ranged:
            v = values[i]
            if v is None:  # not in this frame (a multiplexed signal)
                continue
            if not lo <= v <= hi:  # also catches NaN
                st.range_errors += 1
                st.last_error = f"{name}={v} outside [{lo}, {hi}]"
                return None
        ci = self._counter_idx
        raw_c = values[ci] if ci >= 0 else None
        if raw_c is not None:
            c = int(raw_c)
            last = self._last_counter
            if last >= 0:
                if c == last:
                    st.repeated += 1
                    st.counter_errors += 1
                    st.last_error = f"counter {c} repeated"
                    again = st.frames - self._last_repeat <= COUNTER_REPEAT_WINDOW
                    self._last_repeat = st.frames
                    self._counter_bad(again)
                    return None
                if c != (last + 1) % COUNTER_MODULO:
                    st.counter_errors += 1
                    st.last_error = f"counter {c} after {last}"
                    self.counter_jump = True
                    self._counter_bad()
                else:
                    self.counter_jump = False
                    h = self._counter_hist
                    if h:  # a good counter after bad ones: shift the history (nothing to do otherwise)
                        self._counter_hist = h = (h << 1) & _HIST_MASK
                        self._bad_run = 0
                        if self.counter_fault and not h & ((1 << COUNTER_FAULT_CLEAR) - 1):
                            self.counter_fault = False
            self._last_counter = c
        st.accepted += 1
        st.last_rx_s = now_s
        self._was_stale = False
        return values

    def _counter_bad(self, repeated_again: bool = False) -> None:
        """A wrong or repeated counter: into the history; raise the counter fault by the rules above."""
        self._counter_hist = h = ((self._counter_hist << 1) | 1) & _HIST_MASK
        self._bad_run = run = self._bad_run + 1
        if not self.counter_fault and (
            repeated_again or run >= COUNTER_FAULT_RUN or h.bit_count() >= COUNTER_FAULT_WINDOW[0]
        ):
            self.counter_fault = True
            self.stats.counter_faults += 1
            self.stats.last_error += " (counter fault)"

    def is_stale(self, now_s: float) -> bool:
        """No accepted frame within ``stale_factor`` cycle times of ``now_s`` (or none ever). Counts events."""
        last = self.stats.last_rx_s
        stale = not (now_s - last <= self._stale_after_s)  # NaN (never received) is stale
        if stale and not self._was_stale:
            self.stats.stale_events += 1
        self._was_stale = stale
        return stale


def _fast_accept(ch: RxChannel, decoder: FrameDecoder) -> AcceptFn | None:
    """``accept_values`` for a good frame, generated for ``ch``'s message; None where the generated decoder
    does not apply, or when this module runs compiled (its ``accept_values`` is then native code already).

    Hot-path copy of :meth:`RxChannel.accept_values` (tests/can_bus/test_accept_fast.py holds the two equal,
    values and every counter and flag, on random frame streams of every contract message): the same checks
    in the same order, but only the outcome in which every one passes is taken here — the length right, the
    decode (the generated decoder's own expressions, :func:`~rigctl.can.codec.straight_line_expressions`),
    every ranged signal within its limits, the counter the previous one + 1 with no bad counter in the
    history (or no counter) — with exactly ``accept_values``' effects on the stats and flags; any other frame
    goes to ``accept_values`` untouched, which judges it from its first line. A frame costs one call (the
    validation and the decoder were two, and a loop over the ranged signals)."""
    if not isinstance(RxChannel.accept_values, types.FunctionType):
        return None
    code = straight_line_expressions(decoder.message, decoder.plan)
    if code is None or decoder.length != ch.length:
        return None
    exprs, env = code
    env.update(_ch=ch, _general=ch.accept_values, _MOD=COUNTER_MODULO)
    names = [f"v{i}" for i in range(len(exprs))]
    tests = []
    for j, (i, _, lo, hi) in enumerate(ch._ranged):
        env[f"_lo{j}"], env[f"_hi{j}"] = lo, hi
        tests.append(f"_lo{j} <= v{i} <= _hi{j}")
    body = [
        "def accept(msg, now_s):",
        "    good = False",
        "    try:",
        "        data = msg.data",
        f"        if msg.dlc == {ch.length} and len(data) == {ch.length}:",
        "            x = _from_bytes(data, 'little')",
        *(f"            {n} = {e}" for n, e in zip(names, exprs, strict=True)),
    ]
    ci = ch._counter_idx
    cond = list(tests)
    if ci >= 0:
        body += [f"            c = int(v{ci})", "            last = _ch._last_counter"]
        cond.append("last >= 0 and c != last and c == (last + 1) % _MOD and not _ch._counter_hist")
    body += [
        f"            good = {' and '.join(f'({t})' for t in cond) if cond else 'True'}",
        "    except Exception:  # whatever accept_values makes of it (a decode error is counted there)",
        "        good = False",
        "    if not good:",
        "        return _general(msg, now_s)",
        "    st = _ch.stats",
        "    st.frames += 1",
    ]
    if ci >= 0:
        body += ["    _ch.counter_jump = False", "    _ch._last_counter = c"]
    body += [
        "    st.accepted += 1",
        "    st.last_rx_s = now_s",
        "    _ch._was_stale = False",
        f"    return ({', '.join(names)},)",
    ]
    exec(compile("\n".join(body) + "\n", f"<rigctl.can.validate accept of {ch.name}>", "exec"), env)
    return cast("AcceptFn", env["accept"])
