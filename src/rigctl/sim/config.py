"""Realism section of the rig config for the simulated plant."""

from __future__ import annotations

from rigctl.configbase import StrictModel


class SimConfig(StrictModel):
    """Placeholder until the simulated-plant issue lands."""
