"""Suite-wide: tests that share one resource run on one pytest-xdist worker (``--dist loadgroup``).

Every other test is independent (its own temporary directory, its own in-process bus channel, no fixed port,
no file in the checkout written), so the suite runs in parallel: ``python -m pytest -n auto --dist loadgroup``.
The SocketCAN ``vcan0`` interface is one broadcast bus for the whole machine: two tests on it at once would see
each other's frames, so they are grouped.
"""

from __future__ import annotations

import pytest


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if item.get_closest_marker("vcan") is not None or "vcan0" in item.nodeid:
            item.add_marker(pytest.mark.xdist_group("vcan0"))
