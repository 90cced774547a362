"""The bench's probe programmes (``bench/programmes/``) stay valid programmes of the shipped kinds, with names
of their own: they are run by hand (bench/README.md) and must not rot between runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from rigctl.campaign.programme import load_programme

PROBES = Path(__file__).resolve().parents[1] / "bench" / "programmes"


@pytest.mark.parametrize(
    ("name", "cells"),
    [
        ("probe-other-parameters.yaml", 10),
        ("probe-random-and-repeated.yaml", 13),
        ("probe-random-more-seeds.yaml", 10),
        ("probe-random-valve-variants.yaml", 5),
    ],
)
def test_a_probe_programme_loads_and_is_not_the_shipped_one(name: str, cells: int) -> None:
    probe = load_programme(PROBES / name)
    shipped = load_programme()
    assert len(probe) == cells
    assert {c.kind for c in probe} <= {c.kind for c in shipped}
    assert not {c.name for c in probe} & {c.name for c in shipped}
    every = {p.name for p in PROBES.glob("*.yaml")}
    assert every == {
        "probe-other-parameters.yaml",
        "probe-random-and-repeated.yaml",
        "probe-random-more-seeds.yaml",
        "probe-random-valve-variants.yaml",
    }, "a new probe: add it here"


def test_profiles_inside_a_cells_scenario_come_first() -> None:
    """A cell's scenario may carry ``profiles:`` of its own (a scenario file's schema); they are expanded with the
    scenario, before the cell's own profiles, and a later one wins where they overlap."""
    (cell,) = [
        c for c in load_programme(PROBES / "probe-random-and-repeated.yaml") if "then-random" in c.name
    ]
    steps = cell.adhesion()
    assert steps[0].from_m == 5.0 and steps[0].mu0 == 0.06  # the scenario's repeated patches
    assert any(s.from_m == 30.0 for s in steps)  # then the cell's random rail from 30 m
    assert cell.scenario.profiles == []
