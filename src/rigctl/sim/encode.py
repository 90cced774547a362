"""Lean encoding of the plant's frames: cantools' own compiled bit layout, without its per-call generality.

``cantools.database.Message.encode`` costs 2–5 µs per frame here, most of it dispatch (containers,
multiplexers, choice strings, NamedSignalValue checks) the plant never needs; the packing itself is
``bitstruct.c`` and takes 0.4 µs. :class:`FrameEncoder` builds the same compiled formats with cantools'
``create_encode_decode_formats`` and converts only the scaled signals, so the bytes are cantools' bytes
(``tests/sim/test_sim_encode_bus.py`` checks them against ``Message.encode``) at a fraction of the cost — the
difference between ~10× and ~20× real time for the plant in lockstep.

Signals with scale 1 and offset 0 must be given as ``int``; any value bitstruct refuses (a float, a value
out of the field's range) falls back to ``Message.encode(strict=False)`` so nothing is silently truncated.
"""

from __future__ import annotations

from collections.abc import Mapping

import cantools.database
from cantools.database.utils import create_encode_decode_formats


class FrameEncoder:
    """Physical signal values → payload bytes of one DBC message (byte-identical to cantools)."""

    def __init__(self, message: cantools.database.Message) -> None:
        self.message = message
        self.length = message.length
        formats = create_encode_decode_formats(message.signals, message.length)
        self._little = formats.little_endian
        self._big = formats.big_endian
        self._has_big = any(sig.byte_order == "big_endian" for sig in message.signals)
        self._scaled = tuple(
            (sig.name, float(sig.scale), float(sig.offset))
            for sig in message.signals
            if (sig.scale != 1 or sig.offset != 0) and not sig.is_float
        )
        self._names = tuple(sig.name for sig in message.signals)

    def encode(self, values: Mapping[str, float]) -> bytes:
        raw = dict(values)
        for name, scale, offset in self._scaled:
            raw[name] = round((values[name] - offset) / scale)
        try:
            packed = int.from_bytes(self._little.pack(raw), "little")
            if self._has_big:
                packed |= int.from_bytes(self._big.pack(raw), "big")
        except (TypeError, OverflowError, ValueError, KeyError):
            return self.message.encode(dict(values), scaling=True, padding=False, strict=False)
        return packed.to_bytes(self.length, "big")
