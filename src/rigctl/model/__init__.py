"""Physics of the rig only: friction laws, creep force, caliper and valve, plant, integrators, similitude.

Pure numpy (and scipy for the offline solver only). Nothing here knows of CAN, files or clocks. The names
below are the API other packages build on; see docs/model.md for the equations and every parameter's source.

The offline solver's names (``simulate_brake``, ``optimum``, …) are imported on first use (PEP 562): they
need scipy, whose import costs a run's start-up about half a second, and a run (the real-time stepper, the
simulated plant) never calls them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from rigctl.model.friction import LAW_NAMES, FrictionLaw, make_law, register_law
from rigctl.model.params import PlantParams
from rigctl.model.plant import PlantInputs, PlantTruth, RigConstants, rig_constants
from rigctl.model.stepper import RealtimeStepper
from rigctl.model.valve import Valve

if TYPE_CHECKING:
    from rigctl.model.offline import BrakeResult, Optimum, optimum, simulate_brake, sliding_threshold_nm

_OFFLINE = ("BrakeResult", "Optimum", "optimum", "simulate_brake", "sliding_threshold_nm")


def __getattr__(name: str) -> Any:
    if name in _OFFLINE:
        from rigctl.model import offline

        return getattr(offline, name)
    raise AttributeError(f"module 'rigctl.model' has no attribute {name!r}")


__all__ = [
    "LAW_NAMES",
    "BrakeResult",
    "FrictionLaw",
    "Optimum",
    "PlantInputs",
    "PlantParams",
    "PlantTruth",
    "RealtimeStepper",
    "RigConstants",
    "Valve",
    "make_law",
    "optimum",
    "register_law",
    "rig_constants",
    "simulate_brake",
    "sliding_threshold_nm",
]
