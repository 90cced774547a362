"""Property tests: bounds and symmetries every law and the creep force must keep, whatever the input."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from rigctl.model.caliper import pad_friction_force
from rigctl.model.contact import saturated_force
from rigctl.model.friction import make_law

PHYSICAL = ("constant", "kraft", "fingberg", "periard", "galton")
speeds = st.floats(min_value=-100.0, max_value=100.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(name=st.sampled_from(PHYSICAL), mu0=st.floats(0.01, 1.0), v=speeds)
def test_law_bounded_by_mu0_and_even(name: str, mu0: float, v: float) -> None:
    law = make_law(name, mu0)
    mu = law.mu(v)
    assert 0.0 < mu <= mu0 * (1 + 1e-12)
    assert math.isclose(mu, law.mu(-v), rel_tol=1e-12)


@settings(max_examples=200, deadline=None)
@given(name=st.sampled_from(PHYSICAL), v=st.floats(0.0, 50.0), dv=st.floats(1e-3, 10.0))
def test_law_never_rises_with_sliding_velocity(name: str, v: float, dv: float) -> None:
    law = make_law(name, 0.4)
    assert law.mu(v + dv) <= law.mu(v) + 1e-12


@settings(max_examples=200, deadline=None)
@given(u=st.floats(-1e7, 1e7), w=st.floats(1e-3, 1e4), n=st.floats(1.0, 10.0))
def test_creep_force_odd_bounded_and_below_linear(u: float, w: float, n: float) -> None:
    f = saturated_force(u, w, n)
    assert abs(f) <= w * (1 + 1e-9)
    assert abs(f) <= abs(u) * (1 + 1e-12)
    assert math.copysign(1.0, f) == math.copysign(1.0, u) or f == 0.0
    assert saturated_force(-u, w, n) == -f


@settings(max_examples=200, deadline=None)
@given(v=speeds, fn=st.floats(0.0, 2000.0))
def test_pad_friction_never_exceeds_coulomb(v: float, fn: float) -> None:
    f = pad_friction_force(v, fn, 0.4, 1e6)
    assert abs(f) <= 0.4 * fn * (1 + 1e-12)
    assert f * v >= 0.0
