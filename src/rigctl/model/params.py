"""Physical parameters of the rig (placeholder: the model issue fills this in)."""

from __future__ import annotations

from rigctl.configbase import StrictModel


class PlantParams(StrictModel):
    """Placeholder until the model issue lands."""
