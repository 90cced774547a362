"""The oracle's ideal stop is the true physical optimum of the model: checked against the model itself."""

from __future__ import annotations

import pytest

import rigctl.campaign.oracle as oracle
from rigctl.campaign.bench import BenchCell
from rigctl.config import load_rig_config
from rigctl.model.adhesion import AdhesionTable
from rigctl.model.contact import creep_peak
from rigctl.model.friction import make_law
from rigctl.model.offline import optimum, simulate_brake
from rigctl.model.plant import rig_constants
from rigctl.model.similitude import axle_load_t_to_rig_kg, kmh_to_rig_mps

PARAMS = load_rig_config().plant


def test_oracle_peak_is_the_models_creep_peak() -> None:
    k = rig_constants(PARAMS, axle_load_t_to_rig_kg(16.0))
    law = make_law("fingberg", 0.14)
    table = AdhesionTable(law, k.f11_n, k.normal_force_n, k.saturation_exponent)
    for v in (0.5, 3.0, 10.0, 24.0):
        ref = creep_peak(v, k.f11_n, k.normal_force_n, law, k.saturation_exponent).force_n
        assert table.peak_force(v) == pytest.approx(ref, rel=1e-4)


def test_oracle_equals_the_offline_model_where_the_brake_limits() -> None:
    """Dry rail, 16 t: 8 bar never makes the wheel slide, so the ideal stop is simply braking at 8 bar."""
    cell = BenchCell("dry", 50.0, 16.0, 0.4)
    ideal = oracle.ideal_stop(cell.case())
    ref = simulate_brake(
        PARAMS, axle_load_t_to_rig_kg(16.0), make_law("fingberg", 0.4), kmh_to_rig_mps(50.0), pressure_bar=8.0
    )
    assert not ref.slid
    assert ideal.s_stop_m == pytest.approx(ref.s_stop_from_ramp_m, rel=2e-3)


class _NoLagValve:
    def __init__(self, *args: object) -> None:
        pass

    def step(self, demand_bar: float) -> float:
        return demand_bar


@pytest.mark.parametrize(
    ("mu0", "kmh", "load_t"), [(0.4, 50.0, 12.0), (0.14, 200.0, 22.5), (0.07, 100.0, 16.0)]
)
def test_oracle_beats_the_constant_optimum_torque_and_that_torque_is_the_limit(
    mu0: float, kmh: float, load_t: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Like with like (the offline torque mode has no valve): following the peak is shorter than braking at
    ``optimum()``'s constant torque, and 3 % more than that torque slides — so the oracle is a real bound."""
    mass, v0, law = axle_load_t_to_rig_kg(load_t), kmh_to_rig_mps(kmh), make_law("fingberg", mu0)
    opt = optimum(PARAMS, mass, law, v0)
    at_opt = simulate_brake(PARAMS, mass, law, v0, torque_nm=opt.torque_nm)
    above = simulate_brake(PARAMS, mass, law, v0, torque_nm=1.03 * opt.torque_nm)
    assert not at_opt.slid and above.slid
    monkeypatch.setattr(oracle, "Valve", _NoLagValve)
    ideal = oracle.ideal_stop(BenchCell("c", kmh, load_t, mu0).case())
    assert ideal.s_stop_m < at_opt.s_stop_from_ramp_m
    assert ideal.s_stop_m > 0.85 * at_opt.s_stop_from_ramp_m
