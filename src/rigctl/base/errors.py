"""The small error hierarchy of rigctl (after python-can's): callers catch one base class.

Errors are for the operator's and engineer's side (bad input, missing bus). Inside the control loop nothing
raises: invalid data is flagged and counted, and faults drive the safe state.
"""

from __future__ import annotations


class RigctlError(Exception):
    """Base of every error rigctl raises on purpose."""


class ConfigError(RigctlError, ValueError):
    """A configuration, manoeuvre or scenario file is invalid; the message names the file, field and rule."""


class BusError(RigctlError):
    """The CAN bus could not be opened, or failed in a way the caller must handle."""


class SafetyTrip(RigctlError):
    """Raised outside the loop to report that a run ended in the safe state; carries the cause."""

    def __init__(self, cause: str) -> None:
        super().__init__(cause)
        self.cause = cause
