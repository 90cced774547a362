"""``RxChannel.accept_fast`` (the generated per-message validation, a hot-path copy of ``accept_values``) is
``accept_values``: on random frame streams of every contract message — good frames, counters that repeat,
jump and wrap, values outside their DBC limits, wrong lengths, a frame without a payload — both give the same
values (to the bit) and leave every count and flag the same, frame after frame."""

from __future__ import annotations

import random
from typing import Any

import can
import pytest

from rigctl.can.dbc import COUNTER_SIGNAL, load_dbc
from rigctl.can.validate import RxChannel

_DB = load_dbc()
_STATE = (
    "_last_counter",
    "_was_stale",
    "counter_jump",
    "counter_fault",
    "_bad_run",
    "_last_repeat",
    "_counter_hist",
)


def _state(ch: RxChannel) -> tuple[Any, ...]:
    st = ch.stats
    stats = tuple(repr(getattr(st, f)) for f in st.__dataclass_fields__)
    return (*(getattr(ch, a) for a in _STATE), stats)


def _set_bits(x: int, start: int, length: int, value: int) -> int:
    mask = ((1 << length) - 1) << start
    return (x & ~mask) | ((value << start) & mask)


class _Odd:
    """A frame whose payload is not bytes (``accept_values`` counts it as a decode error)."""

    def __init__(self, length: int) -> None:
        self.dlc = length
        self.data = "x" * length


@pytest.mark.parametrize("name", [m.name for m in _DB.messages])
def test_accept_fast_is_accept_values(name: str) -> None:
    message = _DB.get_message_by_name(name)
    ref, fast = RxChannel(message), RxChannel(message)
    assert fast.accept_fast is not fast.accept_values  # the generated one (pure Python: every message's)
    rnd = random.Random(name)
    counter = next((s for s in message.signals if s.name == COUNTER_SIGNAL), None)
    length = message.length
    c = 0
    for i in range(3000):
        kind = rnd.random()
        x = rnd.getrandbits(8 * length)
        if rnd.random() < 0.6:  # most payloads: the signals' usual small values (within their limits)
            x &= int.from_bytes(bytes([rnd.choice((0, 1, 3, 0x1F))] * length), "little")
        if counter is not None:
            if kind < 0.75:
                c = (c + 1) % (1 << counter.length)
            elif kind < 0.85:
                pass  # repeated
            else:
                c = rnd.getrandbits(counter.length)  # a jump (or by chance the next one)
            x = _set_bits(x, counter.start, counter.length, c)
        data = bytearray(x.to_bytes(length, "little"))
        dlc = length
        if rnd.random() < 0.02:
            data = data[:-1] if rnd.random() < 0.5 else data + b"\0"
            dlc = len(data) if rnd.random() < 0.5 else length
        msg: Any = can.Message(arbitration_id=message.frame_id, data=data, dlc=dlc, check=False)
        if rnd.random() < 0.005:
            msg = _Odd(length)
        t = i * 0.001
        a, b = ref.accept_values(msg, t), fast.accept_fast(msg, t)
        assert repr(a) == repr(b), (i, a, b)
        assert type(a) is type(b)
        assert _state(ref) == _state(fast), i
    # the fast path was taken, and every other outcome too where the message can have it
    assert ref.stats.accepted > 0 and ref.stats.dlc_errors > 0 and ref.stats.decode_errors > 0
    if ref._ranged:
        assert ref.stats.range_errors > 0
    if counter is not None:
        assert ref.stats.repeated > 0 and ref.stats.counter_errors > ref.stats.repeated
