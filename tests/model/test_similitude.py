"""Jaschinski 1:5 similitude against the paper's numbers (NOTES: 12 t → 96 kg, 100 km/h → 12.42 m/s)."""

from __future__ import annotations

import pytest

from rigctl.model import similitude as sim


@pytest.mark.parametrize(("kmh", "mps"), [(50, 6.21), (100, 12.42), (150, 18.63)])
def test_speed(kmh: float, mps: float) -> None:
    assert sim.kmh_to_rig_mps(kmh) == pytest.approx(mps, abs=0.005)
    assert sim.rig_mps_to_kmh(sim.kmh_to_rig_mps(kmh)) == pytest.approx(kmh)


@pytest.mark.parametrize(("t", "kg"), [(12, 96), (16, 128), (22.5, 180), (25, 200)])
def test_mass(t: float, kg: float) -> None:
    assert sim.axle_load_t_to_rig_kg(t) == pytest.approx(kg)
    assert sim.rig_kg_to_axle_load_t(kg) == pytest.approx(t)


def test_derived_factors() -> None:
    assert pytest.approx(5**-0.5) == sim.TIME_FACTOR
    assert sim.ACCELERATION_FACTOR == 1.0
    assert pytest.approx(1 / 125) == sim.FORCE_FACTOR
    assert pytest.approx(1 / 625) == sim.TORQUE_FACTOR
    assert pytest.approx(1 / 3125) == sim.INERTIA_FACTOR
    # acceleration = speed / time is preserved
    assert pytest.approx(1.0) == sim.SPEED_FACTOR / sim.TIME_FACTOR
    assert pytest.approx(1 / 5) == sim.LENGTH_FACTOR
    assert pytest.approx(sim.MASS_FACTOR * sim.LENGTH_FACTOR**2) == sim.INERTIA_FACTOR
