"""Build hook: the wheel carries the shipped data (one copy in the repository, at the top level).

``configs/`` (default rig config, calibration, example manoeuvres), ``drivers/`` (the CAN contract
``rig.dbc`` and the bus bring-up scripts) and ``sim/`` (scenarios, the paper's tables) stay where the
repository's layout documents them; ``build_py`` copies them into ``rigctl/data/`` of the build, so a
non-editable install finds them from any working directory (``rigctl.base.paths.data_root``). An editable
install or ``PYTHONPATH=src`` reads them from the checkout itself, so there is never a second copy to keep
in step. ``tests/test_packaging.py`` builds a wheel and checks every tracked data file is inside.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
DATA_FOLDERS = ("configs", "drivers", "sim")
IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", ".*", "*~")


class build_py_with_data(build_py):
    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return  # the editable package reads the checkout's folders directly
        dest = Path(self.build_lib) / "rigctl" / "data"
        for folder in DATA_FOLDERS:
            target = dest / folder
            if target.exists():
                shutil.rmtree(target)
            shutil.copytree(ROOT / folder, target, ignore=IGNORE)


setup(cmdclass={"build_py": build_py_with_data})
