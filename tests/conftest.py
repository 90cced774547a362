"""Suite-wide test set-up.

* ``tests/vcan`` is importable from every test directory (``from vcan_helpers import ...``): the SocketCAN
  helpers (the plant's readiness handshake, the guest's tolerant rig config) are shared by the vcan tests
  there and the vcan variants of tests elsewhere.
* ``RIGCTL_VCAN_REQUIRED=1`` (set by ``.ci/vcan-suite.sh`` where it has made vcan interfaces): a
  ``vcan``-marked test that skips is reported as a failure, so a CI run that says "all vcan tests passed"
  cannot have skipped one. An expected failure (``xfail``) stays what it is.
* Tests that share one resource run on one pytest-xdist worker (``--dist loadgroup``): every ``vcan``-marked
  test (a SocketCAN vcan interface is one broadcast bus for the whole machine: two tests on it at once would
  see each other's frames). Every other test is independent (its own temporary directory, its own in-process
  bus channel, no fixed port, no file in the checkout written), so the suite runs in parallel:
  ``python -m pytest -n auto --dist loadgroup``.
* The tests that use one of :data:`SHARED_FIXTURES` (module-scoped fixtures that run a whole manoeuvre,
  install a package, build the wheel or solve the paper's tables: 4–16 s each) run on one worker: a module
  fixture is built once per worker that runs a test using it, so spread over two workers each was built
  twice.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "vcan"))

VCAN_REQUIRED = os.environ.get("RIGCTL_VCAN_REQUIRED") == "1"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Iterator[None]:
    outcome = yield
    if not VCAN_REQUIRED or item.get_closest_marker("vcan") is None:
        return
    report = outcome.get_result()
    if report.skipped and not hasattr(report, "wasxfail"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome = "failed"
        report.longrepr = f"vcan test skipped where RIGCTL_VCAN_REQUIRED=1 (vcan interfaces exist): {reason}"


SHARED_FIXTURES = frozenset(
    {
        "plugin_env",  # antiskid/test_external_controllers.py: builds and installs a controller package
        "ok_run",  # e2e/test_e2e_external_ecu.py: a run with the external ECU
        "dry_run",  # runlog/test_runner_log.py: a logged run
        "tables",  # model/test_paper_acceptance.py: the paper's tables
        "two_runs",  # cli/test_cli_analysis.py: two logged runs
        "run_log",  # cli/test_cli_export.py: a logged run
        "wheel",  # test_packaging.py: builds the wheel
        "compiled_python",  # test_compiled_build.py: builds and installs the mypyc wheel (RIGCTL_TEST_MYPYC=1)
    }
)
"""Expensive module-scoped fixtures: the tests using one are kept on one xdist worker (per module)."""


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if item.get_closest_marker("vcan") is not None or "vcan" in item.nodeid:
            item.add_marker(pytest.mark.xdist_group("vcan"))
            continue
        shared = SHARED_FIXTURES.intersection(getattr(item, "fixturenames", ()))
        if shared:
            item.add_marker(pytest.mark.xdist_group(f"{item.nodeid.split('::')[0]}:{min(shared)}"))
