"""Lean encoding of the plant's frames: cantools' own compiled bit layout, without its per-call generality.

``cantools.database.Message.encode`` costs 2–5 µs per frame here, most of it dispatch (containers,
multiplexers, choice strings, NamedSignalValue checks) the plant never needs; the packing itself is
``bitstruct.c`` and takes 0.4 µs. :class:`FrameEncoder` builds the same compiled formats with cantools'
``create_encode_decode_formats`` and converts only the scaled signals, so the bytes are cantools' bytes
(``tests/sim/test_sim_encode_bus.py`` checks them against ``Message.encode``) at a fraction of the cost — the
difference between ~10× and ~20× real time for the plant in lockstep.

Signals with scale 1 and offset 0 must be given as ``int``; any value bitstruct refuses (a float, a value
out of the field's range) falls back to ``Message.encode(strict=False)`` so nothing is silently truncated.

Why not :class:`rigctl.can.codec.FrameEncoder` (the drivers' encoder): its generated straight-line functions
are one Python function of ~25 bytecodes per signal for each message, while this is one small function
shared by every message around a C pack. On the plant's six data messages that measured 0.46 vs 0.77 µs
(WHEEL_ENC, warm) and ~1 µs per frame less in a lockstep run, where the control cycle between two plant
frames leaves the interpreter cold and the cost follows the bytecode executed. Commands are decoded with
the codec's :class:`~rigctl.can.codec.FrameDecoder`.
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
        scaled = self._scaled
        raw: Mapping[str, float]
        if scaled:
            raw = dict(values)
            for name, scale, offset in scaled:
                raw[name] = round((values[name] - offset) / scale)
        else:
            raw = values  # only read by the pack (a message of plain integer signals: no copy)
        try:
            if self._has_big:
                packed = int.from_bytes(self._little.pack(raw), "little") | int.from_bytes(
                    self._big.pack(raw), "big"
                )
                return packed.to_bytes(self.length, "big")
            # the little-endian layout spans the whole payload: reversing its bytes is to_bytes(..., "big")
            return self._little.pack(raw)[::-1]
        except (TypeError, OverflowError, ValueError, KeyError):
            return self.message.encode(dict(values), scaling=True, padding=False, strict=False)
