"""The fast JSON paths write exactly the values (and key order) the stdlib encoder wrote before them."""

from __future__ import annotations

import json
import math
from typing import Any

import can
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rigctl.runlog.writer import _dumps, _frame_json, _stdlib_dumps


def _same(a: bytes, b: bytes) -> None:
    """Equal as JSON values, key order included (NaN never appears: both write null)."""
    assert list(json.loads(a).items()) == list(json.loads(b).items())


RECORDS: list[dict[str, Any]] = [
    {"t_s": 0.001, "phase": "brake", "v": 12.548921582898354, "ok": True, "n": 3},
    {"x": math.nan, "y": math.inf, "z": -math.inf, "w": None},
    {
        "f32": np.float32(0.1),
        "f64": np.float64(1 / 3),
        "i64": np.int64(-7),
        "b": np.bool_(False),
        "nan": np.float64("nan"),
    },
    {"big": 2**70, "small": 1e-5, "huge": 1e16, "tiny": 5e-324},
    {"unicode": "µ — ü", "quote": 'a"b\\c\n'},
]


@pytest.mark.parametrize("rec", RECORDS)
def test_records_encode_like_the_stdlib(rec: dict[str, Any]) -> None:
    _same(_dumps(rec), _stdlib_dumps(rec))
    assert b"NaN" not in _dumps(rec) and b"Infinity" not in _dumps(rec)


def test_non_string_keys_fall_back_to_the_stdlib() -> None:
    assert json.loads(_dumps({1: 2.0, "a": 1})) == {"1": 2.0, "a": 1}


def test_other_objects_are_written_as_their_text_as_before() -> None:
    class Odd:
        def __str__(self) -> str:
            return "odd"

    assert _dumps({"x": Odd()}) == _stdlib_dumps({"x": Odd()}) == b'{"x":"odd"}'


@given(
    st.dictionaries(
        st.text(min_size=1, max_size=12),
        st.one_of(st.floats(), st.integers(-(2**63), 2**63 - 1), st.booleans(), st.text(max_size=8)),
        max_size=20,
    )
)
def test_any_flat_record_encodes_like_the_stdlib(rec: dict[str, Any]) -> None:
    _same(_dumps(rec), _stdlib_dumps(rec))


def _old_frame(msg: can.Message, direction: str) -> bytes:
    """The frame record as the writer built it before (dict + json.dumps)."""
    bus_ns = round(float(msg.timestamp) * 1e9)
    ns = max(bus_ns, 0)
    return json.dumps(
        {
            "timestamp": {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000},
            "bus_timestamp_s": float(msg.timestamp),
            "id": int(msg.arbitration_id),
            "extended": bool(msg.is_extended_id),
            "dlc": int(msg.dlc),
            "data": list(msg.data),
            "direction": direction,
            "error_frame": bool(msg.is_error_frame),
            "remote_frame": bool(msg.is_remote_frame),
        }
    ).encode()


@pytest.mark.parametrize(
    "msg",
    [
        can.Message(arbitration_id=0x123, data=b"\x00\x01\xff", timestamp=0.112, is_extended_id=False),
        can.Message(
            arbitration_id=0x1ABCDE, data=bytearray(8), timestamp=1.7e9 + 0.123456, is_extended_id=True
        ),
        can.Message(arbitration_id=0, is_error_frame=True, timestamp=-1.0),
        can.Message(arbitration_id=0x7FF, is_remote_frame=True, dlc=4, is_extended_id=False, timestamp=3),
        can.Message(
            arbitration_id=np.int64(0x10),
            data=b"\x05",
            timestamp=np.float64(2.5),
            is_extended_id=np.bool_(False),
        ),
    ],
)
@pytest.mark.parametrize("direction", ["rx", "tx"])
def test_frames_encode_like_before(msg: can.Message, direction: str) -> None:
    _same(_frame_json(msg, direction), _old_frame(msg, direction))


def test_a_frame_with_a_nan_timestamp_is_still_valid_json() -> None:
    body = json.loads(_frame_json(can.Message(arbitration_id=1, timestamp=math.nan), "rx"))
    assert body["timestamp"] == {"sec": 0, "nsec": 0} and body["bus_timestamp_s"] is None
