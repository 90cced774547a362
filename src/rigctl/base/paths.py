"""Where the project's data files live, so code finds them from an installed or a source checkout."""

from __future__ import annotations

import os
from pathlib import Path


def project_root() -> Path:
    """The checkout root (holding configs/, drivers/, sim/); override with RIGCTL_ROOT."""
    env = os.environ.get("RIGCTL_ROOT")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "configs").is_dir() and (parent / "drivers").is_dir():
            return parent
    return Path.cwd()


def configs_dir() -> Path:
    return project_root() / "configs"


def default_rig_config() -> Path:
    return configs_dir() / "rig.yaml"


def dbc_path() -> Path:
    return project_root() / "drivers" / "rig.dbc"


def sim_dir() -> Path:
    return project_root() / "sim"


def logs_dir() -> Path:
    return project_root() / "logs"
