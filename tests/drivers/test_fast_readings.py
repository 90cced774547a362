"""The encoder's, the force beam's and the valve's readings built by slot stores (pure Python, every new frame) equal, to
the bit and cycle for cycle, what the dataclasses' constructors build: one lockstep run each way."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest

from rigctl.base.build import compiled_modules
from rigctl.base.paths import data_root
from rigctl.config import load_rig_config
from rigctl.control import loop as loop_mod
from rigctl.control.manoeuvre import load_manoeuvre
from rigctl.control.runner import RunOptions, run_manoeuvre
from rigctl.drivers import encoder, force_beam, valve

_CYCLE = loop_mod.ControlLoop.cycle


def _bits(rd: Any) -> tuple[tuple[type, str], ...]:
    return tuple((type(x), repr(x)) for x in dataclasses.astuple(rd))


def _run(fast: bool, monkeypatch: pytest.MonkeyPatch) -> list[tuple[object, ...]]:
    monkeypatch.setattr(encoder, "_FAST_READING", fast)
    monkeypatch.setattr(force_beam, "_FAST_READING", fast)
    monkeypatch.setattr(valve, "_FAST_READING", fast)
    rows: list[tuple[object, ...]] = []
    orig = _CYCLE

    def cycle(self: loop_mod.ControlLoop, t_s: float, late: float) -> bool:
        keep = orig(self, t_s, late)
        r = self.last_readings
        assert r is not None
        rows.append((_bits(r.wheel), _bits(r.roller), _bits(r.force), _bits(r.valve)))
        return keep

    monkeypatch.setattr(loop_mod.ControlLoop, "cycle", cycle)
    m = load_manoeuvre(Path(data_root() / "configs" / "manoeuvres" / "paper-50kmh-12t.yaml"))
    run_manoeuvre(m, load_rig_config(), RunOptions(clock="lockstep", log_dir=None))
    return rows


def test_fast_readings_equal_the_constructors(monkeypatch: pytest.MonkeyPatch) -> None:
    if not {"rigctl.drivers.encoder", "rigctl.drivers.force_beam", "rigctl.drivers.valve"} & set(
        compiled_modules()
    ):  # plain slots classes: the fast builds run
        assert encoder._FAST_READING and force_beam._FAST_READING and valve._FAST_READING
    fast = _run(True, monkeypatch)
    slow = _run(False, monkeypatch)
    assert len(fast) > 1000 and fast == slow
    assert len({row[0] for row in fast}) > 100  # the wheel's readings change over the run
    assert len({row[3] for row in fast}) > 100  # and the valve's
