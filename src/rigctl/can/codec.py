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

from collections.abc import Mapping
from typing import cast

from cantools.database.can import Message
from cantools.database.conversion import IdentityConversion, LinearConversion
from cantools.database.utils import create_encode_decode_formats

DecodedValues = dict[str, float]
_IDENTITY_INT, _LINEAR, _OTHER = 0, 1, 2


def _simple(message: Message) -> bool:
    """No multiplexer, not a container: one flat layout that the compiled formats describe completely."""
    return not message.is_container and not message.is_multiplexed()


class FrameDecoder:
    """Payload → ``{signal: physical value}``, equal to ``message.decode(data, decode_choices=False,
    scaling=True)`` (same values, same types, same key order)."""

    __slots__ = ("_big", "_has_big", "_has_little", "_little", "_plan", "_simple", "length", "message")

    def __init__(self, message: Message) -> None:
        self.message = message
        self.length = message.length
        self._simple = _simple(message)
        formats = create_encode_decode_formats(message.signals, message.length)
        self._little = formats.little_endian.unpack
        self._big = formats.big_endian.unpack
        self._has_big = any(s.byte_order == "big_endian" for s in message.signals)
        self._has_little = any(s.byte_order != "big_endian" for s in message.signals)
        # (name, scale, offset) in signal order (cantools' key order); scale None: the raw value as is.
        # A NamedSignalConversion without decode_choices converts as its inner conversion, whose scale and
        # offset it exposes.
        plan: list[tuple[str, object, object]] = []
        for s in message.signals:
            conv = s.conversion
            inner = getattr(conv, "_conversion", conv) if conv.choices else conv
            if isinstance(inner, IdentityConversion):
                plan.append((s.name, None, None))
            else:
                plan.append((s.name, inner.scale, inner.offset))
        self._plan = tuple(plan)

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
            out[name] = v if scale is None else v * scale + offset  # type: ignore[operator]
        return out

    def _cantools(self, data: bytes | bytearray) -> DecodedValues:
        return cast("DecodedValues", self.message.decode(data, decode_choices=False, scaling=True))  # type: ignore[arg-type]


class FrameEncoder:
    """Physical values (numbers, every signal given) → payload bytes, equal to ``message.encode(values,
    scaling=True, strict=False)``."""

    __slots__ = ("_big", "_has_big", "_little", "_plan", "_simple", "length", "message")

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

    def encode(self, values: Mapping[str, float]) -> bytes:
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
                    return little[::-1]  # == int.from_bytes(little, "little").to_bytes(length, "big")
                packed = int.from_bytes(little, "little") | int.from_bytes(self._big(raw), "big")
                return packed.to_bytes(self.length, "big")
            except Exception:  # out of the field's range, a missing signal...: cantools decides (and raises)
                pass
        return self.message.encode(dict(values), scaling=True, strict=False)
