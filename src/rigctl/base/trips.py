"""Why a run went to the safe state, as a value: kind, source, detail.

A trip is detected in one place (a watchdog, a driver's validation, the loop's catch-all), decided on in one
place (``rigctl.control.safestate``) and reported everywhere else from the same value: rigctl's heartbeat
error bits (``heartbeat_bits``), the run log's event, the summary's ``cause`` text (``Trip.text``). Nobody
matches substrings of a sentence to find out what happened.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class TripKind(enum.Enum):
    """What went wrong, in classes the safe state and the heartbeat tell apart."""

    ESTOP = "estop"
    """The hardware safety chain latched (button, guard, rigctl's request, rigctl's heartbeat lost)."""
    BUS = "bus"
    """Bus gone, bus-off, transmit failing, unknown-ID flood."""
    STALE = "stale"
    """A node's frames stopped arriving within its timeout."""
    HEARTBEAT = "heartbeat"
    """A node's heartbeat stopped or reports FAULT."""
    INVALID = "invalid"
    """A frame failed the contract: DLC, range, status bits."""
    COUNTER = "counter"
    """Sequence counters wrong or repeated (N in a row)."""
    MASQUERADE = "masquerade"
    """A frame on one of rigctl's own transmit IDs that rigctl did not send."""
    IMPLAUSIBLE = "implausible"
    """A value that the physics or another sensor contradicts: speed steps, frozen values, noise bursts,
    roller encoder against the drive's speed."""
    DEVICE_FAULT = "device_fault"
    """A device reports its own fault (drive, valve)."""
    VALVE = "valve"
    """The valve does not follow its command (tracking error, pressure with vent commanded)."""
    OVERSPEED = "overspeed"
    LOOP = "loop"
    """The control loop itself: a cycle too late."""
    SOFTWARE = "software"
    """An exception inside the control cycle (controller or loop)."""
    WHEEL_LOCK = "wheel_lock"
    """The wheel stood still on a moving roller longer than the limit."""
    TIMEOUT = "timeout"
    """A phase exceeded its time limit."""
    SAFE_STOP = "safe_stop"
    """The safe stop itself did not progress (escalation)."""
    OPERATOR = "operator"
    """The operator aborted (Ctrl-C, SIGTERM, a request)."""


class HeartbeatError(enum.IntFlag):
    """RIGCTL_HEARTBEAT.Errors bits (drivers/rig.dbc): what the nodes see of rigctl's trip."""

    NONE = 0
    LOOP_OVERRUN = 1
    BUS_FAULT = 2
    INPUT_STALE = 4
    IMPLAUSIBLE_INPUT = 8


_BITS: dict[TripKind, HeartbeatError] = {
    TripKind.STALE: HeartbeatError.INPUT_STALE,
    TripKind.HEARTBEAT: HeartbeatError.INPUT_STALE,
    TripKind.BUS: HeartbeatError.BUS_FAULT,
    TripKind.MASQUERADE: HeartbeatError.BUS_FAULT,
    TripKind.COUNTER: HeartbeatError.IMPLAUSIBLE_INPUT,
    TripKind.LOOP: HeartbeatError.LOOP_OVERRUN,
    TripKind.SOFTWARE: HeartbeatError.LOOP_OVERRUN,
    TripKind.INVALID: HeartbeatError.IMPLAUSIBLE_INPUT,
    TripKind.IMPLAUSIBLE: HeartbeatError.IMPLAUSIBLE_INPUT,
    TripKind.VALVE: HeartbeatError.IMPLAUSIBLE_INPUT,
}


@dataclass(frozen=True, slots=True)
class Trip:
    """One reason for the safe state. ``source`` names the device or part (``wheel_encoder``, ``valve``,
    ``bus``, ``loop``, ``antiskid``…); ``detail`` is the operator's sentence (the summary's ``cause``)."""

    kind: TripKind
    source: str
    detail: str
    also: tuple[str, ...] = ()
    """Further sources the trip puts in doubt: two measurements that contradict each other without saying which
    one is wrong are both distrusted by the safe state."""

    @property
    def text(self) -> str:
        return self.detail

    def __str__(self) -> str:
        return self.detail

    def as_dict(self) -> dict[str, str]:
        out = {"kind": self.kind.value, "source": self.source, "detail": self.detail}
        if self.also:
            out["also"] = ", ".join(self.also)
        return out


class TripError(RuntimeError):
    """An exception that already is a trip: raised where a node is judged inside a call the loop makes for
    another purpose (the external anti-skid ECU's port, inside the controller's ``update``). The loop trips
    with :attr:`trip` as it is — a silent ECU is a stale node, not a software fault of the controller."""

    def __init__(self, trip: Trip) -> None:
        super().__init__(trip.detail)
        self.trip = trip


def heartbeat_bits(trip: Trip | None) -> int:
    """The heartbeat's error bits for ``trip`` (0 for none, or a kind the bits do not cover)."""
    return 0 if trip is None else int(_BITS.get(trip.kind, HeartbeatError.NONE))
