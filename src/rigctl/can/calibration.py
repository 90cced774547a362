"""The calibration file (``configs/calibration.yaml``): what turns raw device values into physical ones.

Written by ``rigctl calibrate`` and read by the drivers. Force beam: ``force_n = (raw - offset_counts) *
span_n_per_count`` (offset: the amplifier's zero; span: from a known load), then the run's tare at zero
pressure is subtracted. Valve (optional): the measured characteristic, set-point against steady caliper
pressure, which the valve driver inverts so that the pressure asked for is the pressure obtained.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import yaml
from pydantic import Field, model_validator

from rigctl.base.paths import configs_dir
from rigctl.base.yamlio import StrictModel
from rigctl.can.limits import VALVE_MAX_BAR, VALVE_MIN_BAR


class ForceBeamCalibration(StrictModel):
    offset_counts: float = Field(0.0, description="ADC counts at zero force")
    span_n_per_count: float = Field(
        0.001, gt=0.0, description="newtons per ADC count (1 mN: ±8388 N over the 24-bit range)"
    )
    rated_load_n: float = Field(2000.0, gt=0.0, description="beam rating; above it readings are implausible")
    date: str | None = Field(None, description="when it was calibrated (ISO 8601)")
    reference_load_n: float | None = Field(None, gt=0.0, description="known load used for the span")


class ValvePoint(StrictModel):
    setpoint_bar: float = Field(ge=VALVE_MIN_BAR, le=VALVE_MAX_BAR)
    measured_bar: float = Field(ge=0.0, le=10.0)


class ValveCalibration(StrictModel):
    """Steady-state characteristic from ``rigctl calibrate valve``; empty = the valve is taken as ideal."""

    characteristic: list[ValvePoint] = Field(default_factory=list)
    date: str | None = None

    @model_validator(mode="after")
    def _monotonic(self) -> ValveCalibration:
        pts = self.characteristic
        for a, b in itertools.pairwise(pts):
            if not (b.setpoint_bar > a.setpoint_bar and b.measured_bar > a.measured_bar):
                raise ValueError(
                    "characteristic must be strictly increasing in setpoint_bar and measured_bar"
                )
        if len(pts) == 1:
            raise ValueError("characteristic needs at least two points (or none)")
        return self


class Calibration(StrictModel):
    force_beam: ForceBeamCalibration = Field(default_factory=ForceBeamCalibration)
    valve: ValveCalibration = Field(default_factory=ValveCalibration)


def default_calibration_path() -> Path:
    return configs_dir() / "calibration.yaml"


def load_calibration(path: str | Path | None = None) -> Calibration:
    """Read and validate a calibration file (default ``configs/calibration.yaml``); errors name the field."""
    from rigctl.base.yamlio import load_yaml

    return load_yaml(Calibration, path or default_calibration_path())


def save_calibration(cal: Calibration, path: str | Path | None = None) -> Path:
    """Write ``cal`` as YAML (what ``rigctl calibrate`` does); returns the path written."""
    p = Path(path or default_calibration_path())
    header = "# Calibration of the rig's devices (written by `rigctl calibrate`; format in docs/can.md).\n"
    p.write_text(header + yaml.safe_dump(cal.model_dump(mode="json"), sort_keys=False), encoding="utf-8")
    return p
