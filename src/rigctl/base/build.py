"""Which of rigctl's modules this install runs compiled (the optional mypyc build, issue 16).

``RIGCTL_MYPYC=1 pip install .`` (or ``pip wheel .``) compiles :data:`MYPYC_MODULES` with mypyc (it ships with
mypy) into C extensions beside the pure-Python package; the default install, an editable install and
``PYTHONPATH=src`` stay pure Python. The modules are the lockstep stack's per-cycle path — the loop and its
stages, the drivers' read and decode, the simulated plant's nodes and frames, the stepper, the row store, the
run log's feeder and encoder — where the CPU is spread over many small functions (``bench/README.md``,
"Issue 16: the compiled build"). The same source, the same floats: ``tests/test_compiled_build.py`` holds a
compiled run's summary and every MCAP topic's payloads equal to the pure-Python run's.

Left out on purpose: ``antiskid/adhesion.py`` (its ``AdhesionParams`` dataclass is validated by pydantic from
the field annotations, and a mypyc dataclass's ``tuple[float, float]`` annotation reads ``type``), ``base/trips.py`` (``TripError`` subclasses ``RuntimeError``, which a mypyc native class
cannot), ``runlog/child.py`` (started as ``python -m rigctl.runlog.child``: ``-m`` needs a Python module; what
it calls, ``runlog/writer.py``, is compiled), and everything that runs once per run or per command (config,
CLI, analysis, campaign), where compiling saves nothing worth a build step.

This module imports nothing of rigctl: ``setup.py`` reads :data:`MYPYC_MODULES` from it at build time.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util

ENV_VAR = "RIGCTL_MYPYC"
"""``RIGCTL_MYPYC=1`` at build time (``pip install .``, ``pip wheel .``) builds the compiled modules."""

MYPYC_MODULES: tuple[str, ...] = (
    "rigctl.base.rows",
    "rigctl.base.clock",
    "rigctl.base.state",
    "rigctl.can.codec",
    "rigctl.can.validate",
    "rigctl.can.limits",
    "rigctl.can.tx",
    "rigctl.drivers.device",
    "rigctl.drivers.encoder",
    "rigctl.drivers.force_beam",
    "rigctl.drivers.valve",
    "rigctl.drivers.drive",
    "rigctl.drivers.safety",
    "rigctl.drivers.hardware",
    "rigctl.sim.bus",
    "rigctl.sim.plant",
    "rigctl.sim.nodes.base",
    "rigctl.sim.nodes.drive",
    "rigctl.sim.nodes.encoder",
    "rigctl.sim.nodes.force_beam",
    "rigctl.sim.nodes.safety",
    "rigctl.sim.nodes.valve",
    "rigctl.model.stepper",
    "rigctl.control.loop",
    "rigctl.control.watchdog",
    "rigctl.control.phases",
    "rigctl.control.estimator",
    "rigctl.control.interlocks",
    "rigctl.control.timing",
    "rigctl.control.safestate",
    "rigctl.antiskid.common",
    "rigctl.antiskid.base",
    "rigctl.runlog.writer",
    "rigctl.runlog.mcapfile",
)
"""The modules the mypyc build compiles (dotted names; ``setup.py`` maps them to ``src/`` paths)."""


def compiled_modules() -> tuple[str, ...]:
    """Those of :data:`MYPYC_MODULES` that this interpreter loads from a C extension (empty: pure Python).

    Found by where each module would be loaded from, without importing it (its parent packages are)."""
    suffixes = tuple(importlib.machinery.EXTENSION_SUFFIXES)
    out = []
    for name in MYPYC_MODULES:
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError):
            continue
        if spec is not None and spec.origin is not None and spec.origin.endswith(suffixes):
            out.append(name)
    return tuple(out)
