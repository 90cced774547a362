"""Base class of every config section, kept apart from ``config`` so sections can import it without cycles."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class StrictModel(BaseModel):
    """Unknown keys are errors (a typo must not be silently ignored); values are immutable once loaded."""

    model_config = ConfigDict(extra="forbid", frozen=True)
