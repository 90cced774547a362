"""The backend fixture: every driver test runs on python-can's ``virtual`` bus and, unchanged, on
SocketCAN ``vcan0`` where the interface exists (skipped cleanly otherwise, as python-can's own tests do)."""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from pathlib import Path

import pytest
from drivers_backend import Backend

from rigctl.can.bus import open_bus
from rigctl.can.config import BusConfig

_channel_ids = itertools.count()


def _vcan_present() -> bool:
    return Path("/sys/class/net/vcan0").exists()


@pytest.fixture(
    params=[
        pytest.param("virtual", id="virtual"),
        pytest.param("vcan0", id="vcan0", marks=pytest.mark.vcan),
    ]
)
def backend(request: pytest.FixtureRequest) -> Iterator[Backend]:
    if request.param == "vcan0":
        if not _vcan_present():
            pytest.skip("no SocketCAN vcan0 interface here (drivers/setup-vcan0.sh creates one)")
        cfg = BusConfig(interface="socketcan", channel="vcan0")
    else:
        cfg = BusConfig(interface="virtual", channel=f"rigctl-drivers-test-{next(_channel_ids)}")
    plant = open_bus(cfg, filters=[])
    b = Backend(request.param, cfg, plant)
    try:
        yield b
    finally:
        for hw in b.opened:
            hw.close()
        plant.shutdown()
