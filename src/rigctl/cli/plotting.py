"""``--plots`` of report and compare: matplotlib is an optional extra (the rig PC does not need it)."""

from __future__ import annotations

import importlib.util
from collections.abc import Sequence
from pathlib import Path

from rigctl.base.errors import RigctlError
from rigctl.runlog.reader import Run

PLOTS_HINT = "pip install 'rigctl[plots]'"


def require_matplotlib(flag: str = "--plots") -> None:
    if importlib.util.find_spec("matplotlib") is None:
        raise RigctlError(f"{flag} needs matplotlib, which is not installed: {PLOTS_HINT}")


def write_plots(runs: Sequence[Run], out_dir: Path) -> list[Path]:
    require_matplotlib()
    from rigctl.analysis.plots import write_plots as _write

    return _write(runs, out_dir)
