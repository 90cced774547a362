"""Physics of the rig only: friction laws, creep force, caliper and valve, plant, integrators, similitude.

Pure numpy/scipy. Nothing here knows of CAN, files or clocks. The names below are the API other packages
build on; see docs/model.md for the equations and every parameter's source.
"""

from rigctl.model.friction import LAW_NAMES, FrictionLaw, make_law
from rigctl.model.offline import BrakeResult, Optimum, optimum, simulate_brake, sliding_threshold_nm
from rigctl.model.params import PlantParams
from rigctl.model.plant import PlantInputs, PlantTruth, RigConstants, rig_constants
from rigctl.model.stepper import RealtimeStepper
from rigctl.model.valve import Valve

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
