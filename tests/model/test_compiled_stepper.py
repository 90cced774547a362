"""The optional numba sub-step loop (``rigctl[fast]``) gives the same floats as the pure-Python stepper."""

from __future__ import annotations

import random

import pytest

from rigctl.config import load_rig_config
from rigctl.model.compiled import LAW_IDS
from rigctl.model.friction import LAW_NAMES, make_law
from rigctl.model.plant import PlantInputs
from rigctl.model.stepper import RealtimeStepper

numba = pytest.importorskip("numba", reason="numba not installed (pip install 'rigctl[fast]')")


def test_every_friction_law_of_the_module_has_a_compiled_shape() -> None:
    assert set(LAW_IDS) == set(LAW_NAMES)


def test_a_law_without_a_compiled_shape_runs_the_python_loop() -> None:
    rig = load_rig_config()
    a = RealtimeStepper(rig.plant, 96.0, make_law("galton", 0.1), compiled=False)
    b = RealtimeStepper(rig.plant, 96.0, make_law("galton", 0.1), compiled=True)
    b._law_id = -1  # as for a law registered by a plug-in
    for s in (a, b):
        s.reset(10.0)
        for _ in range(200):
            s.advance(PlantInputs(pressure_cmd_bar=6.0))
    assert a.truth == b.truth


@pytest.mark.parametrize("law", LAW_NAMES)
def test_compiled_stepper_equals_the_python_one_bit_for_bit(law: str) -> None:
    rig = load_rig_config()
    rng = random.Random(hash(law) & 0xFFFF)
    a = RealtimeStepper(rig.plant, 96.0, make_law(law, 0.07), compiled=False)
    b = RealtimeStepper(rig.plant, 96.0, make_law(law, 0.07), compiled=True)
    assert b.compiled and not a.compiled
    a.reset(12.4)
    b.reset(12.4)
    pressure = 0.0
    for k in range(4000):  # coast with the drive, then a braking with random pressure steps and a μ0 patch
        if k % 250 == 0:
            pressure = rng.uniform(0.0, 8.0) if k > 400 else 0.0
        if k == 2000:
            for s in (a, b):
                s.set_law(make_law(law, 0.2))
        inputs = PlantInputs(pressure_cmd_bar=pressure, roller_drive_torque_nm=3.0 if k < 300 else 0.0)
        a.advance(inputs)
        b.advance(inputs)
        assert (a._ww, a._wr, a._thw, a._thr) == (b._ww, b._wr, b._thw, b._thr), k
    assert a.truth == b.truth


def test_compiled_can_be_switched_off_again() -> None:
    rig = load_rig_config()
    s = RealtimeStepper(rig.plant, 96.0, make_law("constant", 0.3), compiled=True)
    assert s.use_compiled(False) is False and not s.compiled
