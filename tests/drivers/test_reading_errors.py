"""Each reading's ``errors`` is its channel's ``RxStats.rejected`` (the readers write the sum out: a property
call less per reading, issue 10's sixth pass). Every term is held by a distinct power of two, so a term left
out (or counted twice) of any copy shows."""

from __future__ import annotations

import pytest
from drivers_backend import Backend


@pytest.mark.parametrize("backend", ["virtual"], indirect=True)  # no traffic: the bus does not matter
@pytest.mark.parametrize("device", ["wheel", "roller", "force", "valve", "drive"])
def test_reading_errors_is_rxstats_rejected(backend: Backend, device: str) -> None:
    hw = backend.hardware()
    dev = getattr(hw, device)
    st = dev.rx.stats
    st.dlc_errors, st.repeated, st.range_errors, st.decode_errors = 1, 2, 4, 8
    st.counter_errors = 16  # not a rejection: never in ``errors``
    st.frames += 1  # a new frame since the last reading: the reading is built afresh
    r = getattr(hw.read(0.001), device)
    assert st.rejected == 15
    assert r.errors == st.rejected
