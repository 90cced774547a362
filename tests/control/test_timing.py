"""Deadline scheduling: overruns skip deadlines (no bursts) and are counted with their size."""

from __future__ import annotations

import pytest

from rigctl.control.timing import DeadlineScheduler


def test_on_time_cycles_advance_one_period() -> None:
    s = DeadlineScheduler(0.001, 0.0)
    for k in range(5):
        now = k * 0.001 + 0.0001
        s.start_cycle(now)
        assert s.end_cycle(now, now + 0.0002) == pytest.approx((k + 1) * 0.001)
    assert s.stats.overruns == 0 and s.stats.skipped_deadlines == 0


def test_overrun_skips_missed_deadlines_instead_of_bursting() -> None:
    s = DeadlineScheduler(0.001, 0.0)
    s.start_cycle(0.0)
    nxt = s.end_cycle(0.0, 0.0035)  # the cycle took 3.5 periods
    assert nxt == pytest.approx(0.004)
    assert s.stats.overruns == 1 and s.stats.skipped_deadlines == 3  # deadlines at 1, 2, 3 ms
    late = s.start_cycle(0.0042)
    assert late == pytest.approx(0.0002)
    summ = s.stats.summary()
    assert summ["late_max_s"] == pytest.approx(0.0002)
    assert summ["compute_max_s"] == pytest.approx(0.0035)
