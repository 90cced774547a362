"""Counters enforced: a wrong or repeated counter is a fault after 3 in a row, or 4 among the last 16 frames, or
two repeats within 16 frames (a second sender interleaving); one lost frame or a node reboot is not; 16 good
counters clear it."""

from __future__ import annotations

import can

from rigctl.can.dbc import load_dbc
from rigctl.can.validate import COUNTER_FAULT_CLEAR, COUNTER_FAULT_RUN, RxChannel

DB = load_dbc()
MSG = DB.get_message_by_name("FORCE_BEAM")


def _frame(counter: int, raw: int = 100) -> can.Message:
    data = MSG.encode({"RawCounts": raw, "Overload": 0, "AmpFault": 0, "AdcSaturated": 0, "Counter": counter})
    return can.Message(arbitration_id=MSG.frame_id, data=data, is_extended_id=False)


def _feed(rx: RxChannel, counters: list[int]) -> list[bool]:
    out = []
    for i, c in enumerate(counters):
        rx.accept_values(_frame(c % 16), i * 1e-3)
        out.append(rx.counter_fault)
    return out


def test_a_lost_frame_or_a_reboot_is_not_a_fault() -> None:
    rx = RxChannel(MSG)
    assert not any(_feed(rx, [0, 1, 2, 5, 6, 7, 0, 1, 2, 3]))  # a gap, then a reboot to 0
    assert rx.stats.counter_errors == 2 and rx.stats.counter_faults == 0


def test_three_wrong_counters_in_a_row_are_a_fault() -> None:
    rx = RxChannel(MSG)
    faults = _feed(rx, [0, 1, 2, 9, 3, 12])  # 9 after 2, 3 after 9, 12 after 3
    assert faults == [False, False, False, False, False, True] and COUNTER_FAULT_RUN == 3
    assert rx.stats.counter_faults == 1 and "counter fault" in rx.stats.last_error


def test_a_frozen_sender_repeating_its_counter_is_a_fault() -> None:
    rx = RxChannel(MSG)
    assert _feed(rx, [4, 5, 5, 5, 5]) == [False, False, False, True, True]  # the second repeat


def test_a_second_sender_copying_the_counters_is_a_fault() -> None:
    """A rogue that sends each counter right after the real node: good, repeated, good, repeated… never
    three in a row; the second repeat within 16 frames is the fault."""
    rx = RxChannel(MSG)
    seq = [c for k in range(8) for c in (k, k)]  # 0 0 1 1 2 2 ...
    faults = _feed(rx, seq)
    assert not any(faults[:3]) and faults[3] and faults[-1]


def test_a_second_sender_one_counter_ahead_is_a_fault_at_the_second_repeat() -> None:
    """A rogue whose counters run one ahead of the node's is accepted, and every one of the node's frames
    becomes a repeat: bad, good, bad, good — never three in a row, and four of sixteen only at the node's
    fourth frame (40 ms of SAFETY_ESTOP: past the campaign's allowance). Two repeats within 16 frames are a
    second sender; one repeat, a lost frame and a reboot are not."""
    rx = RxChannel(MSG)
    seq = [5, 6] + [c for k in range(7, 14) for c in (k, k)]  # node 5, rogue 6, node 6 (repeat), rogue 7, …
    faults = _feed(rx, seq)
    assert faults.index(True) == 5  # the node's second repeat (its counter 7 after the rogue's 7)
    rx = RxChannel(MSG)
    assert not any(_feed(rx, [0, 1, 1, 2, 3, 5, 6, 0, 1, *list(range(2, 20))]))  # one repeat, a gap, a reboot
    rx = RxChannel(MSG)
    assert not any(_feed(rx, [0, 1, 1, *list(range(2, 20)), 3]))  # two repeats 19 frames apart


def test_sixteen_good_counters_clear_the_fault() -> None:
    rx = RxChannel(MSG)
    _feed(rx, [0, 7, 14, 3])
    assert rx.counter_fault
    good = [(3 + i) % 16 for i in range(1, COUNTER_FAULT_CLEAR + 1)]
    faults = [False] * len(good)
    for i, c in enumerate(good):
        rx.accept_values(_frame(c), 1.0 + i * 1e-3)
        faults[i] = rx.counter_fault
    assert all(faults[:-1]) and not faults[-1]


def test_the_reading_carries_the_fault_and_is_not_valid() -> None:
    from rigctl.can.calibration import ForceBeamCalibration
    from rigctl.drivers.force_beam import ForceBeam

    beam = ForceBeam(DB, ForceBeamCalibration())
    for i, c in enumerate([0, 1, 2, 3]):
        beam.handle(_frame(c), i * 1e-3)
    r = beam.reading(0.004)
    assert r.valid and not r.counter_fault
    for i, c in enumerate([9, 1, 12]):
        beam.handle(_frame(c), 0.005 + i * 1e-3)
    r = beam.reading(0.008)
    assert r.counter_fault and not r.valid and not r.stale
