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


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if item.get_closest_marker("vcan") is not None or "vcan" in item.nodeid:
            item.add_marker(pytest.mark.xdist_group("vcan"))
