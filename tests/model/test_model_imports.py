"""rigctl.model without scipy: a run (config, plant, stepper, simulated plant, control loop) never imports it;
the offline solver's names load it on first use (issue 10)."""

from __future__ import annotations

import subprocess
import sys

_PROBE = """
import sys
import rigctl.model, rigctl.config, rigctl.sim.plant, rigctl.control.runner
from rigctl.config import load_rig_config
from rigctl.model import make_law, rig_constants, RealtimeStepper
rig = load_rig_config()
rig_constants(rig.plant, 96.0)
RealtimeStepper(rig.plant, 96.0, make_law("kraft", 0.4), frame_s=1e-3).reset(10.0)
print(sorted(m for m in sys.modules if m.split(".")[0] == "scipy")[:3])
from rigctl.model import simulate_brake
print("scipy" in sys.modules, simulate_brake.__module__)
"""


def test_a_run_does_not_import_scipy_and_the_offline_solver_loads_lazily() -> None:
    out = subprocess.run(
        [sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=120, check=True
    )
    assert out.stdout.split("\n")[:2] == ["[]", "True rigctl.model.offline"], out.stdout + out.stderr


def test_unknown_attribute_is_an_attribute_error() -> None:
    import pytest

    import rigctl.model

    with pytest.raises(AttributeError, match="no attribute 'nosuch'"):
        rigctl.model.nosuch  # noqa: B018
