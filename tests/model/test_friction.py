"""Friction laws against hand-computed values (eqs. 7, 9–11), scaling, evenness, derivatives, names."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import numpy.typing as npt
import pytest

from rigctl.base.errors import ConfigError
from rigctl.model import friction
from rigctl.model.friction import (
    _REGISTRY,
    DEFAULT_VELOCITY_SCALE_MPS,
    FINGBERG_VELOCITY_SCALE_MPS,
    LAW_NAMES,
    FrictionLaw,
    LawShape,
    law_names,
    make_law,
    register_law,
)

# (law, u = |v|/scale, hand value of mu/mu0)
HAND = [
    ("constant", 3.0, 1.0),
    ("kraft", 0.0, 1.0),
    ("kraft", 1.0, 1.0 - 0.5 * math.exp(-0.138) - 0.5 * math.exp(-6.9)),  # 0.563950...
    ("kraft", 10.0, 1.0 - 0.5 * 0.98629478 - 0.5 * 0.50157607),
    ("fingberg", 0.0, 1.0),
    ("fingberg", 1.0, 50 / 101 + 0.1 / 1.2),  # 0.578383
    ("fingberg", 10.0, 0.25 + 0.1 / 10.2),
    ("fingberg_printed", 0.0, 0.0),
    ("fingberg_printed", 1.0, 50 / 101 - 0.1 / 1.2),  # 0.411716
    ("periard", 10.0, 1 / 1.3),
    ("galton", 10.0, 1.18 / 1.97),
]


@pytest.mark.parametrize(("name", "u", "expected"), HAND)
def test_law_matches_hand_value(name: str, u: float, expected: float) -> None:
    law = make_law(name, 0.4, velocity_scale_mps=0.5)
    assert law.mu(u * 0.5) == pytest.approx(0.4 * expected, rel=1e-6)
    assert law.mu(-u * 0.5) == pytest.approx(0.4 * expected, rel=1e-6)  # even in v


def test_hand_values_spot_check_numbers() -> None:
    # the literals, so a wrong formula in both places cannot hide
    assert make_law("kraft", 1.0, 1.0).mu(1.0) == pytest.approx(0.56395, abs=1e-5)
    assert make_law("fingberg", 1.0, 1.0).mu(1.0) == pytest.approx(0.578383, abs=1e-6)
    assert make_law("fingberg_printed", 1.0, 1.0).mu(1.0) == pytest.approx(0.411716, abs=1e-6)
    assert make_law("galton", 1.0, 1.0).mu(1e6) == pytest.approx(0.018 / 0.097, rel=1e-3)


def test_printed_fingberg_cannot_give_the_tables() -> None:
    """NOTES: the printed eq. 9 gives μ(0) = 0 and never exceeds 0.435·μ0."""
    u = np.linspace(0.0, 50.0, 20001)
    f = make_law("fingberg_printed", 1.0, 1.0).mu(u)
    assert f[0] == 0.0
    assert 0.43 < float(np.max(f)) < 0.436


@pytest.mark.parametrize("name", law_names())
def test_every_registered_law_vectorised_equals_scalar(name: str) -> None:
    """Issue 10: a law's vectorised branch (adhesion tables, offline peaks) and its scalar one (the stepper)
    are one definition; hold them equal for every registered law on a dense grid, signs and extremes."""
    v = np.concatenate([np.linspace(-5.0, 5.0, 401), [0.0, 1e-9, -1e-9, 1e-3, 50.0, -1e4, 1e8]])
    law = make_law(name, 0.3)
    arr = law.mu(v)
    assert isinstance(arr, np.ndarray) and arr.dtype == np.float64 and arr.shape == v.shape
    np.testing.assert_allclose(arr, [law.mu_scalar(float(x)) for x in v], rtol=1e-12, atol=0)
    assert law_names()[: len(LAW_NAMES)] == LAW_NAMES


def test_the_paper_laws_take_the_fast_array_paths() -> None:
    """None of the shipped laws falls back to the element-wise path (~20x slower on an adhesion grid)."""
    assert {n: _REGISTRY[n].array_path for n in LAW_NAMES} == {
        "constant": "own",
        "kraft": "own",
        "fingberg": "broadcast",
        "periard": "broadcast",
        "galton": "broadcast",
        "fingberg_printed": "broadcast",
    }


@pytest.fixture
def scratch_registry() -> Iterator[None]:
    before = dict(_REGISTRY)
    yield
    _REGISTRY.clear()
    _REGISTRY.update(before)


def test_a_new_law_is_one_class(scratch_registry: None) -> None:
    """A law written with math.exp and an `if` (not array-safe) still runs everywhere: make_law, the
    vectorised creep curve, the adhesion table and the real-time stepper."""
    from rigctl.model.adhesion import AdhesionTable
    from rigctl.model.params import PlantParams
    from rigctl.model.plant import PlantInputs, rig_constants
    from rigctl.model.stepper import RealtimeStepper

    @register_law
    class Exponential(LawShape):
        name = "exponential_test"

        @staticmethod
        def f(u: float) -> float:
            return 1.0 if u <= 0.0 else 0.4 + 0.6 * math.exp(-u)

        @staticmethod
        def df(u: float) -> float:
            return 0.0 if u <= 0.0 else -0.6 * math.exp(-u)

    assert Exponential.array_path == "elementwise"
    assert "exponential_test" in law_names()
    law = make_law("Exponential_Test", 0.4)
    v = np.linspace(-2.0, 2.0, 9)
    np.testing.assert_allclose(law.mu(v), [law.mu_scalar(float(x)) for x in v], rtol=1e-12)
    k = rig_constants(PlantParams(), 96.0)
    table = AdhesionTable(law, k.f11_n, k.normal_force_n, k.saturation_exponent)
    assert 0.0 < table.peak_force(10.0) <= 0.4 * k.normal_force_n
    st = RealtimeStepper(PlantParams(), 96.0, law, frame_s=1e-3)
    st.reset(10.0)
    inputs = PlantInputs(pressure_cmd_bar=4.0)
    for _ in range(200):
        st.step(inputs)
    assert math.isfinite(st.truth.wheel_speed_mps)


def test_register_law_refuses_a_disagreeing_or_incomplete_law(scratch_registry: None) -> None:
    class Wrong(LawShape):
        name = "wrong_test"

        @staticmethod
        def f(u: float) -> float:
            return 1.0 / (1.0 + u)

        @staticmethod
        def df(u: float) -> float:
            return -1.0 / ((1.0 + u) * (1.0 + u))

        @staticmethod
        def f_array(u: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
            return 1.0 / (1.0 + 2.0 * u)  # a typo in the copy

    with pytest.raises(ValueError, match="f_array disagrees with f"):
        register_law(Wrong)

    class NoSlope(LawShape):
        name = "noslope_test"

        @staticmethod
        def f(u: float) -> float:
            return 1.0

    with pytest.raises(ValueError, match="define f and df"):
        register_law(NoSlope)

    class Twice(LawShape):
        name = "fingberg"
        f = friction.Fingberg.f
        df = friction.Fingberg.df

    with pytest.raises(ValueError, match="registered twice"):
        register_law(Twice)
    assert "wrong_test" not in law_names() and "noslope_test" not in law_names()


@pytest.mark.parametrize("name", LAW_NAMES)
def test_derivative_matches_finite_difference(name: str) -> None:
    law = make_law(name, 0.4)
    for v in (0.003, 0.05, 0.4, 3.0, -0.2):
        h = 1e-7
        fd = (law.mu_scalar(v + h) - law.mu_scalar(v - h)) / (2 * h)
        assert law.dmu_dv_scalar(v) == pytest.approx(fd, rel=1e-4, abs=1e-9)


def test_default_scales() -> None:
    assert pytest.approx(1 / math.sqrt(5)) == DEFAULT_VELOCITY_SCALE_MPS
    assert make_law("periard", 0.4).velocity_scale_mps == pytest.approx(DEFAULT_VELOCITY_SCALE_MPS)
    assert make_law("fingberg", 0.4).velocity_scale_mps == FINGBERG_VELOCITY_SCALE_MPS
    assert FrictionLaw("fingberg", 0.4).velocity_scale_mps == FINGBERG_VELOCITY_SCALE_MPS
    # the scale stretches the velocity axis
    a, b = make_law("periard", 0.4, 1.0), make_law("periard", 0.4, 2.0)
    assert a.mu(1.0) == pytest.approx(b.mu(2.0))


def test_fingberg_default_falls_like_the_tables_need() -> None:
    """NOTES: the tables need μ to fall ≈ 3.5–4 % of μ0 per cm/s near zero sliding; our default ≈ 3.8 %."""
    law = make_law("fingberg", 1.0)
    drop_per_cm_s = 1.0 - law.mu(0.01)
    assert 0.03 < drop_per_cm_s < 0.045


def test_unknown_name_lists_valid_names() -> None:
    with pytest.raises(ConfigError, match=r"unknown name.*constant, kraft, fingberg, periard, galton"):
        make_law("coulomb", 0.4)
    with pytest.raises(ConfigError, match="mu0"):
        make_law("constant", -0.1)
    with pytest.raises(ConfigError, match="velocity_scale"):
        make_law("constant", 0.4, 0.0)


def test_names_are_case_insensitive() -> None:
    assert make_law(" Fingberg ", 0.4).name == "fingberg"
