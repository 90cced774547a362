"""Lean decode/encode of one DBC message: cantools' own compiled bit layout, without its per-call generality.

``cantools`` ``Message.decode`` costs ~1.7–2.4 µs per frame here and ``Message.encode`` ~2.7 µs, most of it
dispatch (containers, multiplexers, truncation, choice strings, strict checks) a plain contract message never
needs; the bit (un)packing itself is ``bitstruct.c`` and takes ~0.3 µs. These classes use the formats
cantools compiles (``create_encode_decode_formats``) and cantools' own conversions (``raw * scale + offset``
with the conversion's own scale and offset objects on decode, ``numeric_scaled_to_raw`` on encode), so the
results are cantools' results — values, their types and the dict's key order (``tests/can_bus/
test_can_codec.py`` checks it against ``Message.decode``/``encode`` on random payloads). A multiplexed or
container message, a payload of the wrong length, or anything bitstruct refuses goes to cantools unchanged,
so errors are cantools' errors too.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from typing import cast

from cantools.database.can import Message
from cantools.database.conversion import IdentityConversion, LinearConversion
from cantools.database.utils import create_encode_decode_formats

DecodedValues = dict[str, float]
ValuesFn = Callable[[bytes | bytearray], Sequence[float]]
_IDENTITY_INT, _LINEAR, _OTHER = 0, 1, 2


def _simple(message: Message) -> bool:
    """No multiplexer, not a container: one flat layout that the compiled formats describe completely."""
    return not message.is_container and not message.is_multiplexed()


def _flat_little_integer_layout(message: Message) -> bool:
    """Flat (not multiplexed/container), every signal a little-endian integer, within the payload and not
    overlapping another: then each signal is plain bits ``start .. start+length`` of the payload read as
    one little-endian integer, exactly as cantools' compiled format lays it out."""
    if not _simple(message) or not message.signals:
        return False
    if any(s.byte_order == "big_endian" or s.conversion.is_float for s in message.signals):
        return False
    spans = sorted((s.start, s.start + s.length) for s in message.signals)
    if spans[0][0] < 0 or spans[-1][1] > 8 * message.length:
        return False
    return all(a_end <= b_start for (_, a_end), (b_start, _) in itertools.pairwise(spans))


def _straight_line_decoder(message: Message, plan: Sequence[tuple[str, object, object]]) -> ValuesFn | None:
    """A generated function ``payload -> values in signal order`` for a flat message of little-endian integer
    signals: one ``int.from_bytes`` and a shift, mask (and sign fold) per signal, then cantools' own
    ``raw * scale + offset`` with the conversion's own scale and offset objects. No per-call loop, no C
    extension to fault in: with the caches cold (the plant ran since the last cycle) it costs less than half
    of bitstruct's unpack. None for any other layout (the dict path handles those)."""
    code = straight_line_expressions(message, plan)
    if code is None:
        return None
    exprs, env = code
    src = f"def decode(data):\n    x = _from_bytes(data, 'little')\n    return ({', '.join(exprs)},)\n"
    exec(compile(src, f"<rigctl.can.codec decoder of {message.name}>", "exec"), env)
    return cast("ValuesFn", env["decode"])


def straight_line_expressions(
    message: Message, plan: Sequence[tuple[str, object, object]]
) -> tuple[list[str], dict[str, object]] | None:
    """The generated decoder's code: one expression per signal (in signal order) of the payload read as one
    little-endian integer ``x``, and the names they use (``_from_bytes``, each scaled signal's ``_s{i}`` and
    ``_o{i}``: the conversion's own objects). The one source of the decoder and of the validation that
    decodes inline (:class:`~rigctl.can.validate.RxChannel`'s ``accept_fast``). None for other layouts."""
    if not _flat_little_integer_layout(message):
        return None
    env: dict[str, object] = {"_from_bytes": int.from_bytes}
    exprs = []
    for i, (s, (_, scale, offset)) in enumerate(zip(message.signals, plan, strict=True)):
        e = f"((x >> {s.start}) & {(1 << s.length) - 1:#x})"
        if s.is_signed:
            sign = 1 << (s.length - 1)
            e = f"(({e} ^ {sign:#x}) - {sign:#x})"
        if scale is not None:
            env[f"_s{i}"], env[f"_o{i}"] = scale, offset
            e = f"{e} * _s{i} + _o{i}"
        exprs.append(e)
    return exprs, env


class FrameDecoder:
    """Payload → physical values, equal to ``message.decode(data, decode_choices=False, scaling=True)``.

    ``decode`` gives cantools' dict (same values, same types, same key order); ``decode_values`` the same
    values as a sequence in signal order (``names``), without building a dict — the drivers' per-frame path.
    For the contract's layout (little-endian integer signals) that is a generated straight-line function
    (``values_fn``, for payloads of exactly ``length`` bytes); anything else takes the dict path."""

    __slots__ = (
        "_big",
        "_has_big",
        "_has_little",
        "_little",
        "_plan",
        "_simple",
        "length",
        "message",
        "names",
        "plan",
        "values_fn",
    )

    def __init__(self, message: Message) -> None:
        self.message = message
        self.length = message.length
        self.names = tuple(s.name for s in message.signals)
        self._simple = _simple(message)
        formats = create_encode_decode_formats(message.signals, message.length)
        self._little = formats.little_endian.unpack
        self._big = formats.big_endian.unpack
        self._has_big = any(s.byte_order == "big_endian" for s in message.signals)
        self._has_little = any(s.byte_order != "big_endian" for s in message.signals)
        # (name, scale, offset) in signal order (cantools' key order); scale None: the raw value as is.
        # A NamedSignalConversion without decode_choices converts as its inner conversion (its scale and
        # offset).
        plan: list[tuple[str, object, object]] = []
        for s in message.signals:
            conv = s.conversion
            inner = getattr(conv, "_conversion", conv) if conv.choices else conv
            if isinstance(inner, IdentityConversion):
                plan.append((s.name, None, None))
            else:
                plan.append((s.name, inner.scale, inner.offset))
        self._plan = tuple(plan)
        self.plan = self._plan
        """(name, scale, offset) per signal in signal order (scale None: the raw value as is)."""
        self.values_fn = _straight_line_decoder(message, plan)
        """``payload of exactly length bytes -> values in signal order``, or None for other layouts."""

    def decode(self, data: bytes | bytearray) -> DecodedValues:
        if not self._simple or len(data) != self.length:
            return self._cantools(data)
        try:
            if self._has_big:
                raw = dict(self._big(data))
                if self._has_little:
                    raw.update(self._little(data[::-1]))
            else:
                raw = self._little(data[::-1])
        except Exception:  # bitstruct's errors differ by build; let cantools raise its own
            return self._cantools(data)
        out: DecodedValues = {}
        for name, scale, offset in self._plan:
            v = raw[name]
            out[name] = v if scale is None else v * scale + offset
        return out

    def decode_values(self, data: bytes | bytearray) -> Sequence[float]:
        """The values of ``decode`` in signal order; a signal ``decode`` leaves out (multiplexed) is None."""
        fn = self.values_fn
        if fn is not None and len(data) == self.length:
            return fn(data)
        d = self.decode(data)
        return [d.get(name) for name in self.names]  # type: ignore[misc]

    def _cantools(self, data: bytes | bytearray) -> DecodedValues:
        return cast("DecodedValues", self.message.decode(data, decode_choices=False, scaling=True))  # type: ignore[arg-type]


class FrameEncoder:
    """Physical values (numbers, every signal given) → payload bytes, equal to ``message.encode(values,
    scaling=True, strict=False)``: the one encoder of rigctl, shared by the drivers' :class:`~rigctl.can.tx.
    TxChannel` and the simulated plant's nodes.

    Fast path (every signal a plain integer or a linear non-float one, no multiplexer, no container — the
    whole contract): the scaled signals converted with cantools' rule (``round((v - offset) / scale)``), the
    rest handed to cantools' compiled bitstruct format as they are — one small function around a C pack,
    shared by every message. That beat a straight-line function generated per message (0.46 vs 0.77 µs for
    WHEEL_ENC, and ~1 µs per frame in a lockstep run, where the caches are cold and the cost follows the
    bytecode executed). Whatever the fast path refuses (an integer signal given as a float, a value out of its
    field, a choice name, a missing signal) takes the general path: cantools' conversion per signal, then
    cantools itself, so the bytes and the errors are cantools' (``tests/can_bus/test_can_codec.py`` holds
    both paths equal to ``Message.encode`` on every DBC message and on a test DBC of the other layouts).
    """

    __slots__ = (
        "_big",
        "_has_big",
        "_little",
        "_plan",
        "_scaled",
        "_simple",
        "exact_by_value",
        "length",
        "message",
    )

    def __init__(self, message: Message) -> None:
        self.message = message
        self.length = message.length
        self._simple = _simple(message)
        formats = create_encode_decode_formats(message.signals, message.length)
        self._little = formats.little_endian.pack
        self._big = formats.big_endian.pack
        self._has_big = any(s.byte_order == "big_endian" for s in message.signals)
        # cantools' numeric_scaled_to_raw, inlined for the two common kinds: a plain integer signal (an int
        # passes unchanged: round(int) is the int) and a linear non-float one (round((v - offset) / scale))
        plan: list[tuple[str, int, object, object, object]] = []
        for s in message.signals:
            conv = s.conversion
            inner = getattr(conv, "_conversion", conv) if conv.choices else conv
            if type(inner) is IdentityConversion and not inner.is_float:
                plan.append((s.name, _IDENTITY_INT, None, None, None))
            elif type(inner) is LinearConversion and not inner.is_float:
                plan.append((s.name, _LINEAR, inner.scale, inner.offset, None))
            else:
                plan.append((s.name, _OTHER, None, None, conv.numeric_scaled_to_raw))
        self._plan = tuple(plan)
        fast = self._simple and all(kind != _OTHER for _, kind, _, _, _ in plan)
        self._scaled: tuple[tuple[str, object, object], ...] | None = (
            tuple((name, scale, offset) for name, kind, scale, offset, _ in plan if kind == _LINEAR)
            if fast
            else None
        )
        """(name, scale, offset) of the linear signals when the fast path applies, else None."""
        self.exact_by_value = self._scaled is not None
        """Every signal an integer or a linear non-float one (no multiplexer): values equal as numbers (``1``,
        ``1.0``, ``True``; ``0.0``, ``-0.0``) encode to the same bytes, so a caller may keep payloads by value."""

    def encode(self, values: Mapping[str, float]) -> bytes:
        scaled = self._scaled
        if scaled is not None:
            try:
                raw: Mapping[str, float]
                if scaled:
                    raw = dict(values)
                    for name, scale, offset in scaled:
                        raw[name] = round((values[name] - offset) / scale)  # type: ignore[operator]
                else:
                    raw = values  # only read by the pack (plain integer signals: no copy)
                if not self._has_big:
                    # the little-endian layout spans the whole payload: reversed, it is to_bytes(..., "big")
                    return self._little(raw)[::-1]
                packed = int.from_bytes(self._little(raw), "little") | int.from_bytes(self._big(raw), "big")
                return packed.to_bytes(self.length, "big")
            except (TypeError, OverflowError, ValueError, KeyError):
                pass  # a float for an integer, out of range, a choice name, missing: the general path decides
        return self._general(values)

    def _general(self, values: Mapping[str, float]) -> bytes:
        if self._simple:
            try:
                raw: dict[str, int | float] = {}
                for name, kind, scale, offset, to_raw in self._plan:
                    v = values[name]
                    if not isinstance(v, (int, float)):
                        raise TypeError(name)  # a str choice, a NamedSignalValue: cantools' business
                    if kind == _IDENTITY_INT:
                        raw[name] = v if type(v) is int else round(v)
                    elif kind == _LINEAR:
                        raw[name] = round((v - offset) / scale)  # type: ignore[operator]
                    else:
                        raw[name] = to_raw(v)  # type: ignore[operator]
                little = self._little(raw)
                if not self._has_big:
                    return little[::-1]
                packed = int.from_bytes(little, "little") | int.from_bytes(self._big(raw), "big")
                return packed.to_bytes(self.length, "big")
            except Exception:  # out of the field's range, a missing signal...: cantools decides (and raises)
                pass
        return self.message.encode(dict(values), scaling=True, strict=False)
