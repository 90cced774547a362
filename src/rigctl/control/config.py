"""Loop and safety sections of the rig config."""

from __future__ import annotations

from pydantic import Field

from rigctl.configbase import StrictModel


class LoopConfig(StrictModel):
    rate_hz: float = Field(1000.0, gt=0, le=10_000)


class SafetyConfig(StrictModel):
    """Placeholder until the runner issue lands."""
