"""One simulated node per DBC node (``BU_``): the other side of ``drivers/rig.dbc``."""

from rigctl.sim.nodes.base import NodeContext, SimNode
from rigctl.sim.nodes.drive import DriveNode
from rigctl.sim.nodes.encoder import RollerEncoderNode, WheelEncoderNode
from rigctl.sim.nodes.force_beam import AmplifierCalibration, ForceBeamNode
from rigctl.sim.nodes.safety import SafetyNode
from rigctl.sim.nodes.valve import ValveNode

__all__ = [
    "AmplifierCalibration",
    "DriveNode",
    "ForceBeamNode",
    "NodeContext",
    "RollerEncoderNode",
    "SafetyNode",
    "SimNode",
    "ValveNode",
    "WheelEncoderNode",
]
