"""FrameDecoder / FrameEncoder against cantools itself, on random payloads and values: the same values, the
same types, the same key order, the same bytes — for every message of the contract and for a test DBC with
the layouts the contract does not use (big endian, float, integer scale with offset, choices, multiplexed)."""

from __future__ import annotations

import math
import re

import can
import cantools
import pytest
from cantools.database.can import Database, Message
from hypothesis import given, settings
from hypothesis import strategies as st

from rigctl.can.codec import FrameDecoder, FrameEncoder
from rigctl.can.dbc import load_dbc
from rigctl.can.tx import TxChannel

TEST_DBC = """VERSION ""
BS_:
BU_: A B
BO_ 100 MIXED: 8 A
 SG_ BigU : 7|12@0+ (1,0) [0|4095] "" B
 SG_ BigS : 11|10@0- (0.5,-3) [-259|252.5] "" B
 SG_ LitInt : 32|8@1+ (2,10) [10|520] "" B
 SG_ LitChoice : 40|4@1+ (1,0) [0|15] "" B
 SG_ LitNeg : 44|20@1- (0.01,1.5) [-5000|5000] "" B
BO_ 103 LITTLE: 7 A
 SG_ USmall : 1|3@1+ (1,0) [0|7] "" B
 SG_ SNeg : 6|13@1- (0.25,-1.5) [-1025.5|1022.25] "" B
 SG_ IntLin : 20|8@1+ (2,10) [10|520] "" B
 SG_ Named : 30|4@1+ (1,0) [0|15] "" B
 SG_ Wide : 34|21@1- (1,0) [-1048576|1048575] "" B
BO_ 101 FLOATY: 8 A
 SG_ F32 : 0|32@1- (1,0) [0|0] "" B
 SG_ F32b : 39|32@0- (2,1) [0|0] "" B
BO_ 102 MUXED: 4 A
 SG_ Mux M : 0|4@1+ (1,0) [0|15] "" B
 SG_ SigA m0 : 8|8@1+ (1,0) [0|255] "" B
 SG_ SigB m1 : 8|16@1- (0.1,0) [-3276.8|3276.7] "" B
VAL_ 100 LitChoice 0 "Off" 1 "On" 7 "Seven" ;
VAL_ 103 Named 2 "Two" 3 "Three" ;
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
        assert x == y or (
            isinstance(x, float) and math.isnan(x) and isinstance(y, float) and math.isnan(y)
        ), (k, x, y)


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
        dec = FrameDecoder(message)
        _same(dec.decode(buf), expected)
        # the sequence form (the drivers' path): the same values in signal order, None where decode has none
        seq = dec.decode_values(buf)
        _same({n: v for n, v in zip(dec.names, seq, strict=True) if v is not None}, expected)
        assert [n for n, v in zip(dec.names, seq, strict=True) if v is None] == [
            s.name for s in message.signals if s.name not in expected
        ]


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


@pytest.mark.parametrize("name", ["VALVE_CMD", "DRIVE_CMD", "RIGCTL_HEARTBEAT"])
def test_tx_frame_is_the_keyword_built_message(name: str) -> None:
    """TxChannel fills its can.Message's slots directly (cheaper): every field as the keyword form gives."""
    tx = TxChannel(load_dbc().get_message_by_name(name))
    tx.counter = 7
    msg = tx.build(1.25)
    data = tx.message.encode(tx.values, scaling=True, strict=False)
    ref = can.Message(
        arbitration_id=tx.frame_id,
        is_extended_id=False,
        data=data,
        dlc=len(data),
        timestamp=1.25,
        is_rx=False,
    )
    for attr in can.Message.__slots__:
        if not attr.startswith("_") and attr != "__weakref__":
            assert getattr(msg, attr) == getattr(ref, attr), attr
    assert bytes(msg.data) == data and tx.message.decode(msg.data)["Counter"] == 7


@pytest.mark.parametrize(
    ("name", "bad"),
    [
        ("VALVE_CMD", {"PressureSetpoint": 70.0}),
        ("VALVE_CMD", {"PressureSetpoint": -0.5}),
        ("DRIVE_CMD", {"Counter": 16}),
        ("DRIVE_CMD", {"Enable": "on"}),
        ("LITTLE", {"Wide": 1 << 20}),
        ("LITTLE", {"SNeg": float("nan")}),
        ("LITTLE", {"Named": "Three"}),
    ],
)
def test_encode_out_of_range_is_cantools(name: str, bad: dict[str, object]) -> None:
    """What bitstruct refuses (a raw value that does not fit, NaN, a str) takes cantools' path: the same
    error, or for a choice name the same bytes."""
    db = load_dbc() if name != "LITTLE" else _test_db()
    m = db.get_message_by_name(name)
    values = {s.name: 0 for s in m.signals} | bad
    try:
        expected = m.encode(values, scaling=True, strict=False)
    except Exception as exc:
        with pytest.raises(type(exc)) as ours:
            FrameEncoder(m).encode(values)  # type: ignore[arg-type]
        assert str(ours.value) == str(exc)
        return
    assert FrameEncoder(m).encode(values) == expected  # type: ignore[arg-type]


def test_fast_paths_cover_the_contract() -> None:
    """Every message of the contract (and LITTLE) decodes by the generated straight-line code and encodes
    by the bitstruct fast path; the others fall back (and are equal to cantools all the same, above)."""
    fast_dec = {m.name for m in MESSAGES if FrameDecoder(m).values_fn is not None}
    fast_enc = {m.name for m in MESSAGES if FrameEncoder(m)._scaled is not None}
    assert fast_dec == {m.name for m in load_dbc().messages} | {"LITTLE"}
    assert fast_enc >= {m.name for m in load_dbc().messages}
    assert "MUXED" not in fast_enc and "FLOATY" not in fast_enc


@pytest.mark.parametrize("message", load_dbc().messages, ids=lambda m: m.name)
def test_encode_integer_signal_given_as_float_is_cantools(message: Message) -> None:
    """The fast path refuses a float for an integer signal (bitstruct wants an int): the general path
    rounds it as cantools does, so the bytes are the same."""
    values = {s.name: float(round(((s.minimum or 0) + (s.maximum or 0)) / 2)) for s in message.signals}
    assert FrameEncoder(message).encode(values) == message.encode(values, scaling=True, strict=False)


@pytest.mark.parametrize("name", ["VALVE_CMD", "DRIVE_CMD", "RIGCTL_HEARTBEAT", "WSP_INPUTS"])
def test_tx_payloads_kept_by_value_are_cantools_bytes(name: str) -> None:
    """TxChannel keeps encoded payloads by their values (``FrameEncoder.exact_by_value``): on values that
    repeat, that are equal as numbers in other types (1, 1.0, True; 0.0, -0.0) and that move, every frame's
    payload is cantools' encoding of that frame's values, and most frames were a lookup."""
    import random

    rng = random.Random(3)
    tx = TxChannel(load_dbc().get_message_by_name(name))
    assert tx._cacheable
    names = [s for s in tx.values if s != "Counter"]
    pool: list[dict[str, float]] = []
    frames = 0
    for k in range(3000):
        if pool and rng.random() < 0.7:
            values = dict(rng.choice(pool))
        else:
            values = {}
            for s in names:
                lo, hi = tx._limits.get(s, (0.0, 1.0))
                v = rng.choice((lo, hi, 0.0, -0.0, 1, 1.0, True, False, rng.uniform(lo, hi)))
                values[s] = v if lo <= v <= hi else lo
            pool.append(values)
        for s, v in values.items():
            tx.values[s] = v
        tx.counter = k % 16
        msg = tx.build(k * 1e-3)
        ref = tx.message.encode(dict(tx.values), scaling=True, strict=False)
        assert bytes(msg.data) == ref, (k, tx.values)
        frames += 1
    assert len(tx._payloads) < frames / 2


def test_tx_channel_keeps_the_dbc_phase() -> None:
    """Every command is due at the first call; one with a ``GenMsgStartDelayTime`` (RIGCTL_HEARTBEAT, 7 ms)
    next at its delay on the run's clock, then every cycle (its phase)."""
    db = load_dbc()
    hb, drive = (
        TxChannel(db.get_message_by_name("RIGCTL_HEARTBEAT")),
        TxChannel(db.get_message_by_name("DRIVE_CMD")),
    )
    assert drive.due(0.0)
    sent = []
    for k in range(40):
        t = k * 0.001
        if hb.due(t):
            hb.mark_sent(t)
            sent.append(k)
    assert sent == [0, 7, 17, 27, 37]
