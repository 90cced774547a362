"""A classic CAN data frame as ``can.Message(..., check=False)`` builds it, its slots filled directly.

python-can's constructor is general (keywords, checks, conversions): ~0.6 µs a frame, most of what building
one costs. rigctl builds a few frames per millisecond on either side of the bus — the drivers' commands
(:class:`~rigctl.can.tx.TxChannel`), the simulated plant's frames and the in-process bus's copies
(:mod:`rigctl.sim.bus`) — so they fill the slots themselves when the Message has exactly the slots below
(python-can 4.x); a future version with another field falls back to the constructor.
``tests/sim/test_sim_bus.py`` and ``tests/can_bus/test_can_codec.py`` hold every such frame equal to the
constructor's.
"""

from __future__ import annotations

import can

FIELDS = frozenset(
    {
        "timestamp",
        "arbitration_id",
        "is_extended_id",
        "is_remote_frame",
        "is_error_frame",
        "channel",
        "dlc",
        "data",
        "is_fd",
        "is_rx",
        "bitrate_switch",
        "error_state_indicator",
    }
)
FAST_NEW = frozenset(can.Message.__slots__) - {"__weakref__"} == FIELDS
"""The fields of python-can 4.x's Message; if a future version adds one, :func:`filled_frame` uses the
constructor instead of filling the slots itself."""
_new = can.Message.__new__


def filled_frame(
    timestamp: float,
    arbitration_id: int,
    data: bytes | bytearray,
    dlc: int,
    is_extended_id: bool,
    channel: can.typechecking.Channel | None,
    is_rx: bool,
) -> can.Message:
    """A data frame (not remote, not error, not FD) with its slots filled directly: the constructor's message
    at a third of the cost. ``data`` is copied into a new bytearray, as the constructor does."""
    if not FAST_NEW:
        return can.Message(
            timestamp=timestamp,
            arbitration_id=arbitration_id,
            is_extended_id=is_extended_id,
            channel=channel,
            dlc=dlc,
            data=data,
            is_rx=is_rx,
            check=False,
        )
    m = _new(can.Message)
    m.timestamp = timestamp
    m.arbitration_id = arbitration_id
    m.is_extended_id = is_extended_id
    m.is_remote_frame = False
    m.is_error_frame = False
    m.channel = channel
    m.dlc = dlc
    m.data = bytearray(data)
    m.is_fd = False
    m.is_rx = is_rx
    m.bitrate_switch = False
    m.error_state_indicator = False
    return m
