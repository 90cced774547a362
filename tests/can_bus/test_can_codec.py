"""FrameDecoder / FrameEncoder against cantools itself, on random payloads and values: the same values, the
same types, the same key order, the same bytes — for every message of the contract and for a test DBC with
the layouts the contract does not use (big endian, float, integer scale with offset, choices, multiplexed)."""

from __future__ import annotations

import math
import re

import cantools
import pytest
from cantools.database.can import Database, Message
from hypothesis import given, settings
from hypothesis import strategies as st

from rigctl.can.codec import FrameDecoder, FrameEncoder
from rigctl.can.dbc import load_dbc

TEST_DBC = """VERSION ""
BS_:
BU_: A B
BO_ 100 MIXED: 8 A
 SG_ BigU : 7|12@0+ (1,0) [0|4095] "" B
 SG_ BigS : 11|10@0- (0.5,-3) [-259|252.5] "" B
 SG_ LitInt : 32|8@1+ (2,10) [10|520] "" B
 SG_ LitChoice : 40|4@1+ (1,0) [0|15] "" B
 SG_ LitNeg : 44|20@1- (0.01,1.5) [-5000|5000] "" B
BO_ 101 FLOATY: 8 A
 SG_ F32 : 0|32@1- (1,0) [0|0] "" B
 SG_ F32b : 39|32@0- (2,1) [0|0] "" B
BO_ 102 MUXED: 4 A
 SG_ Mux M : 0|4@1+ (1,0) [0|15] "" B
 SG_ SigA m0 : 8|8@1+ (1,0) [0|255] "" B
 SG_ SigB m1 : 8|16@1- (0.1,0) [-3276.8|3276.7] "" B
VAL_ 100 LitChoice 0 "Off" 1 "On" 7 "Seven" ;
SIG_VALTYPE_ 101 F32 : 1;
SIG_VALTYPE_ 101 F32b : 1;
"""


def _test_db() -> Database:
    db = cantools.database.load_string(TEST_DBC, database_format="dbc")
    assert isinstance(db, Database)
    return db


MESSAGES = [*load_dbc().messages, *_test_db().messages]
IDS = [m.name for m in MESSAGES]


def _same(a: dict[str, object], b: dict[str, object]) -> None:
    assert list(a) == list(b)  # key order too (the monitor shows the values in this order)
    for k in a:
        x, y = a[k], b[k]
        assert type(x) is type(y), (k, x, y)
        assert x == y or (isinstance(x, float) and math.isnan(x) and isinstance(y, float) and math.isnan(y)), (
            k, x, y)


@pytest.mark.parametrize("message", MESSAGES, ids=IDS)
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_decode_equals_cantools(message: Message, data: st.DataObject) -> None:
    payload = data.draw(st.binary(min_size=message.length, max_size=message.length))
    for buf in (payload, bytearray(payload)):
        try:
            expected = message.decode(buf, decode_choices=False, scaling=True)
        except cantools.database.DecodeError as exc:  # a multiplexer value without a layout
            with pytest.raises(type(exc), match="^" + re.escape(str(exc)) + "$"):
                FrameDecoder(message).decode(buf)
            continue
        _same(FrameDecoder(message).decode(buf), expected)


@pytest.mark.parametrize("message", MESSAGES, ids=IDS)
def test_decode_wrong_length_is_cantools(message: Message) -> None:
    dec = FrameDecoder(message)
    long = bytes(range(message.length + 2))
    _same(dec.decode(long), message.decode(long, decode_choices=False, scaling=True))
    with pytest.raises(cantools.database.DecodeError):
        dec.decode(b"\x00" * (message.length - 1))


def _value(draw: st.DrawFn, message: Message, name: str) -> float:
    s = message.get_signal_by_name(name)
    if s.is_float:
        return draw(st.floats(-1e6, 1e6, width=32))
    raw_lo = -(1 << (s.length - 1)) if s.is_signed else 0
    raw_hi = (1 << (s.length - 1)) - 1 if s.is_signed else (1 << s.length) - 1
    raw = draw(st.integers(raw_lo, raw_hi))
    if s.scale == 1 and s.offset == 0:
        return raw if draw(st.booleans()) else float(raw)
    # a physical value anywhere within the raw range (not only on the grid: rounding must agree)
    return raw * s.scale + s.offset + draw(st.floats(-0.49, 0.49)) * s.scale


@st.composite
def _values(draw: st.DrawFn, message: Message) -> dict[str, float]:
    return {s.name: _value(draw, message, s.name) for s in message.signals}


@pytest.mark.parametrize("message", [m for m in MESSAGES if not m.is_multiplexed()], ids=lambda m: m.name)
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_encode_equals_cantools(message: Message, data: st.DataObject) -> None:
    values = data.draw(_values(message))
    assert FrameEncoder(message).encode(values) == message.encode(values, scaling=True, strict=False)


def test_encode_falls_back_to_cantools() -> None:
    db = _test_db()
    mux = db.get_message_by_name("MUXED")
    v = {"Mux": 1, "SigB": -12.3}
    assert FrameEncoder(mux).encode(v) == mux.encode(v, scaling=True, strict=False)
    mixed = db.get_message_by_name("MIXED")
    named = {"BigU": 1, "BigS": 0.5, "LitInt": 12, "LitChoice": "Seven", "LitNeg": 0.0}
    assert FrameEncoder(mixed).encode(named) == mixed.encode(named, scaling=True, strict=False)
    too_big = named | {"LitChoice": 1, "BigU": 5000}
    with pytest.raises(Exception) as ours:
        FrameEncoder(mixed).encode(too_big)
    with pytest.raises(Exception) as theirs:
        mixed.encode(too_big, scaling=True, strict=False)
    assert type(ours.value) is type(theirs.value) and str(ours.value) == str(theirs.value)
