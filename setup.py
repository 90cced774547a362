"""Build hook: the wheel carries the shipped data (one copy in the repository, at the top level).

``configs/`` (default rig config, calibration, example manoeuvres), ``drivers/`` (the CAN contract
``rig.dbc`` and the bus bring-up scripts) and ``sim/`` (scenarios, the paper's tables) stay where the
repository's layout documents them; ``build_py`` copies them into ``rigctl/data/`` of the build, so a
non-editable install finds them from any working directory (``rigctl.base.paths.data_root``). An editable
install or ``PYTHONPATH=src`` reads them from the checkout itself, so there is never a second copy to keep
in step. ``tests/test_packaging.py`` builds a wheel and checks every tracked data file is inside.

The optional compiled build (issue 16): ``RIGCTL_MYPYC=1 pip install .`` (or ``pip wheel .``) also compiles the
per-cycle modules listed in ``src/rigctl/base/build.py`` with mypyc into C extensions (the pure-Python files
stay beside them; Python loads the extension first). mypy, and rigctl's own dependencies so that mypy sees the
same types as ``python -m mypy`` does, are then build requirements (``setup_requires``, which setuptools'
PEP 517 backend hands to pip); a C compiler and the Python headers must be on the machine. Without the
variable nothing of this runs: the default install is the pure-Python package, as before. An editable install
refuses it (compiled modules in ``src/`` would shadow the ``.py`` files being edited).
"""

from __future__ import annotations

import os
import runpy
import shutil
import sys
import tomllib
from pathlib import Path

from setuptools import setup
from setuptools.command.build_ext import build_ext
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


_BUILD = runpy.run_path(str(ROOT / "src" / "rigctl" / "base" / "build.py"))
MYPYC = os.environ.get(_BUILD["ENV_VAR"], "").strip() == "1"
# the compiler is a build requirement: capped at the releases tried (mypy 2.5 refused a logging.Handler subclass
# in a compiled module, which had built with 1.x), so that a new mypy cannot break the build unseen
MYPYC_REQUIRES = ["mypy>=1.10,<2.6", "types-PyYAML>=6.0"]


def _mypyc_extensions() -> list:
    """The compiled modules' extensions (``RIGCTL_MYPYC=1``), or none.

    setuptools runs this file twice under pip: first to ask for the build requirements (``egg_info`` /
    ``dist_info``, where mypy may not be installed yet: ``setup_requires`` names it), then to build, where a
    missing mypy is an error, not a silent pure-Python wheel."""
    if not MYPYC or {"egg_info", "dist_info"}.intersection(sys.argv):
        return []  # metadata only: nothing is compiled (and mypy may not be installed yet)
    try:
        from mypyc.build import mypycify
    except ImportError:
        raise SystemExit(
            f"{_BUILD['ENV_VAR']}=1: the compiled build needs mypy (pip install 'mypy>=1.10')"
        ) from None
    paths = ["src/" + name.replace(".", "/") + ".py" for name in _BUILD["MYPYC_MODULES"]]
    return mypycify(paths, opt_level="3")


class build_ext_mypyc(build_ext):
    def run(self) -> None:
        if self.extensions and (getattr(self, "editable_mode", False) or self.inplace):
            raise SystemExit(
                f"{_BUILD['ENV_VAR']}=1 builds a wheel or a non-editable install (pip install .); in an editable "
                "install the compiled modules would shadow the .py files in src/ (unset it for pip install -e .)"
            )
        super().run()


def _setup_requires() -> list[str]:
    if not MYPYC:
        return []
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["dependencies"]
    return MYPYC_REQUIRES + list(deps)


setup(
    cmdclass={"build_py": build_py_with_data, "build_ext": build_ext_mypyc},
    ext_modules=_mypyc_extensions(),
    setup_requires=_setup_requires(),
)
