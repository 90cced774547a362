"""Bus section (``can:``) of the rig config: which python-can interface to open, and how.

Everything python-can needs is here and passed explicitly, so a stray ``~/.canrc`` or ``CAN_INTERFACE``
variable on the rig PC can never change which bus rigctl talks to.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import Field

from rigctl.base.yamlio import StrictModel


class EncoderEstimatorConfig(StrictModel):
    """Speed estimator of the incremental encoders (see docs/can.md, "Speed estimation").

    The speed is Δcount/Δt_node over the shortest window that is at least ``min_window_s`` long and holds at
    least ``min_counts`` counts, capped at ``max_window_s``; no count change over ``max_window_s`` is 0.
    """

    min_window_s: float = Field(0.004, gt=0.0, le=0.1, description="shortest window: sets noise at speed")
    min_counts: int = Field(32, ge=1, le=100_000, description="counts a window must hold at low speed")
    max_window_s: float = Field(
        0.1, gt=0.0, le=2.0, description="longest window: sets the standstill latency"
    )
    max_speed_radps: float = Field(
        2000.0, gt=0.0, description="a count jump implying more than this is a node reset, not motion"
    )


class BusConfig(StrictModel):
    """How to open the bus and how the drivers read it."""

    interface: str = Field("socketcan", min_length=1, description="python-can interface name")
    channel: str = Field("can0", min_length=1, description="channel (can0, vcan0, a virtual channel name...)")
    bitrate: int = Field(1_000_000, gt=0, le=1_000_000, description="classic CAN bit rate, bit/s")
    kernel_filters: bool = Field(
        True,
        description="SocketCAN: receive only the IDs rigctl consumes (plus error frames); False counts unknown IDs",
    )
    error_frames: bool = Field(True, description="ask SocketCAN for error frames (bus-off, error-passive...)")
    dbc: Path | None = Field(None, description="CAN contract; None = drivers/rig.dbc")
    calibration: Path | None = Field(None, description="calibration file; None = configs/calibration.yaml")
    encoder: EncoderEstimatorConfig = Field(default_factory=EncoderEstimatorConfig)
    valve_rate_limit_bar_per_s: float | None = Field(
        None, gt=0.0, description="optional slew limit of the valve set-point (venting is never limited)"
    )
    interface_options: dict[str, Any] = Field(
        default_factory=dict, description="extra keyword arguments for the python-can interface"
    )
