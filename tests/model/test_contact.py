"""Hertz contact, Kalker f11 and the creep force of eq. 5 against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rigctl.model.contact import (
    creep_force,
    creep_peak,
    creepage,
    hertz_contact,
    kalker_c11,
    saturated_force,
)
from rigctl.model.friction import make_law
from rigctl.model.params import PlantParams
from rigctl.model.plant import rig_constants, wheel_roller_forces

E, NU = 2.1e11, 0.3


def test_kalker_table_nodes() -> None:
    assert kalker_c11(1.0, 0.25) == pytest.approx(4.12)
    assert kalker_c11(1.0, 0.0) == pytest.approx(3.40)
    assert kalker_c11(0.5, 0.5) == pytest.approx(4.83)
    assert kalker_c11(2.0, 0.25) == pytest.approx(5.10)  # b/a = 0.5
    # between the ν columns (quadratic through 0, 0.25, 0.5) at a/b = 1, ν = 0.3: ≈ 4.32
    assert 4.25 < kalker_c11(1.0, 0.3) < 4.4


def test_hertz_circular_contact_matches_hand_formula() -> None:
    """Equal curvatures in both directions: a = b = (3 N R_e / (4 E*))^(1/3), R_e = 1/(2A)."""
    n = 470.88
    r = 0.1  # wheel and roller of radius 0.1 in both directions -> A = B = 10
    hz = hertz_contact(n, r, r, r, r, E, NU)
    e_star = E / (2 * (1 - NU**2))
    re = 1.0 / (2.0 * 10.0)
    a = (3 * n * re / (4 * e_star)) ** (1 / 3)
    assert hz.a_m == pytest.approx(a, rel=1e-9)
    assert hz.b_m == pytest.approx(a, rel=1e-9)
    g = E / (2 * (1 + NU))
    assert hz.f11_n == pytest.approx(g * a * a * kalker_c11(1.0, NU), rel=1e-9)


def test_hertz_ellipse_orientation_and_load_scaling() -> None:
    # a flat wheel on a roller with a large crown: the ellipse is wider than long (a < b)
    hz1 = hertz_contact(470.88, 0.092, 0.18, None, 18.0, E, NU)
    assert hz1.a_m < hz1.b_m
    # semi-axes grow like N^(1/3), so f11 like N^(2/3)
    hz2 = hertz_contact(8 * 470.88, 0.092, 0.18, None, 18.0, E, NU)
    assert hz2.a_m / hz1.a_m == pytest.approx(2.0, rel=1e-6)
    assert hz2.f11_n / hz1.f11_n == pytest.approx(4.0, rel=1e-6)
    # nearly circular 1:5 UIC60 crown (60 mm): the value docs/model.md quotes
    hz3 = hertz_contact(470.88, 0.092, 0.18, None, 0.06, E, NU)
    assert hz3.a_over_b == pytest.approx(1.01, abs=0.01)
    assert hz3.f11_n == pytest.approx(1.13e5, rel=0.01)


def test_saturated_force_limits() -> None:
    # linear for small u, saturating at the limit, odd
    assert saturated_force(1.0, 1000.0, 2.0) == pytest.approx(1.0, rel=1e-6)
    assert saturated_force(1e9, 100.0, 2.0) == pytest.approx(100.0, rel=1e-6)
    assert saturated_force(-50.0, 100.0, 3.0) == -saturated_force(50.0, 100.0, 3.0)
    # n = 2 is eq. 5 exactly as printed: u / sqrt(1 + (u/w)^2)
    assert saturated_force(300.0, 100.0, 2.0) == pytest.approx(300.0 / math.sqrt(10.0))
    # n = 4 at u = w: w / 2^(1/4)
    assert saturated_force(100.0, 100.0, 4.0) == pytest.approx(100.0 / 2**0.25)
    assert saturated_force(10.0, 0.0, 2.0) == 0.0


def test_creepage_sign_and_floor() -> None:
    assert creepage(9.9, 10.0, 0.0) == pytest.approx(0.01)  # braking: wheel slower -> positive
    assert creepage(10.1, 10.0, 0.0) == pytest.approx(-0.01)
    # at standstill the floor keeps it finite
    assert creepage(0.0, 0.0, 0.01) == 0.0
    assert creepage(-0.001, 0.0, 0.01) == pytest.approx(0.1)


def test_creep_force_hand_value() -> None:
    law = make_law("constant", 0.4)
    f11, n = 3.5e5, 470.88
    xi = 0.001
    u = f11 * xi
    w = 0.4 * n
    assert creep_force(xi, 0.0124, f11, n, law, 2.0) == pytest.approx(u / math.sqrt(1 + (u / w) ** 2))


def test_constant_law_peak_is_the_99_percent_point() -> None:
    law = make_law("constant", 0.4)
    pk = creep_peak(12.0, 3.5e5, 470.88, law, 2.0)
    assert pk.force_n == pytest.approx(0.99 * 0.4 * 470.88, rel=1e-6)
    assert pk.force_ratio == pytest.approx(0.99, rel=1e-6)


def test_fingberg_peak_is_a_stationary_point() -> None:
    k = rig_constants(PlantParams(), 96.0)
    law = make_law("fingberg", 0.4)
    v = 10.7
    pk = creep_peak(v, k.f11_n, k.normal_force_n, law, 2.0)
    for d in (0.97, 1.03):
        xi = pk.creepage * d
        assert creep_force(xi, xi * v, k.f11_n, k.normal_force_n, law, 2.0) < pk.force_n
    assert 0.9 < pk.force_ratio < 1.0
    # lower μ0 moves the peak to lower creepage (paper section 3.3)
    low = creep_peak(v, k.f11_n, k.normal_force_n, make_law("fingberg", 0.2), 2.0)
    assert low.creepage < pk.creepage


def test_contact_jacobian_matches_finite_differences() -> None:
    k = rig_constants(PlantParams(), 96.0)
    law = make_law("fingberg", 0.4)
    for vw, vr in ((12.39, 12.42), (9.0, 10.0), (0.001, 0.003), (5.0, 4.99)):
        c = wheel_roller_forces(vw, vr, k, law)
        h = 1e-8
        dvw = (
            wheel_roller_forces(vw + h, vr, k, law).force_n - wheel_roller_forces(vw - h, vr, k, law).force_n
        ) / (2 * h)
        dvr = (
            wheel_roller_forces(vw, vr + h, k, law).force_n - wheel_roller_forces(vw, vr - h, k, law).force_n
        ) / (2 * h)
        assert c.dF_dvw == pytest.approx(dvw, rel=1e-4, abs=1e-3)
        assert c.dF_dvr == pytest.approx(dvr, rel=1e-4, abs=1e-3)


def test_elliptic_integrals_equal_scipy() -> None:
    """hertz_contact's plain-math K(m), E(m) (AGM) against scipy.special over the range it uses."""
    from scipy import special

    from rigctl.model.contact import ellipke

    ms = np.concatenate([np.linspace(0.0, 0.999, 400), 1.0 - np.logspace(-3, -12, 40)])
    got = np.array([ellipke(float(m)) for m in ms])
    np.testing.assert_allclose(got[:, 0], special.ellipk(ms), rtol=1e-13)
    np.testing.assert_allclose(got[:, 1], special.ellipe(ms), rtol=1e-13)


@pytest.mark.parametrize("ratio", [1.0001, 1.7, 42.0, 295.0, 1e5, 1e7])
def test_hertz_axis_ratio_solves_johnson(ratio: float) -> None:
    from scipy import optimize, special

    from rigctl.model.contact import _axis_ratio

    def resid(k: float) -> float:
        m = 1.0 - k * k
        kk, ee = special.ellipk(m), special.ellipe(m)
        return float((ee / (k * k) - kk) / (kk - ee) - ratio)

    assert _axis_ratio(ratio) == pytest.approx(
        optimize.brentq(resid, 1e-4, 1 - 1e-9, xtol=1e-14), rel=1e-10
    )  # flat near 1
