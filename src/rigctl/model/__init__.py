"""Physics of the rig only: friction laws, creep force, caliper and valve, plant, integrators, similitude.

Pure numpy/scipy. Nothing here knows of CAN, files or clocks. The names below are the API other packages
build on; see docs/model.md for the equations and every parameter's source.

The names are imported on first use (PEP 562): ``import rigctl.model.params`` must not pay for scipy's
stiff solver (``offline``, ~0.4 s) on the way to a control loop's first cycle.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rigctl.model.friction import LAW_NAMES, FrictionLaw, make_law
    from rigctl.model.offline import BrakeResult, Optimum, optimum, simulate_brake, sliding_threshold_nm
    from rigctl.model.params import PlantParams
    from rigctl.model.plant import PlantInputs, PlantTruth, RigConstants, rig_constants
    from rigctl.model.stepper import RealtimeStepper
    from rigctl.model.valve import Valve

_WHERE = {
    "LAW_NAMES": "friction",
    "FrictionLaw": "friction",
    "make_law": "friction",
    "BrakeResult": "offline",
    "Optimum": "offline",
    "optimum": "offline",
    "simulate_brake": "offline",
    "sliding_threshold_nm": "offline",
    "PlantParams": "params",
    "PlantInputs": "plant",
    "PlantTruth": "plant",
    "RigConstants": "plant",
    "rig_constants": "plant",
    "RealtimeStepper": "stepper",
    "Valve": "valve",
}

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
    "rig_constants",
    "simulate_brake",
    "sliding_threshold_nm",
]


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value
