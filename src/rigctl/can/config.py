"""Bus section of the rig config."""

from __future__ import annotations

from rigctl.configbase import StrictModel


class BusConfig(StrictModel):
    interface: str = "socketcan"
    channel: str = "can0"
    bitrate: int = 1_000_000
