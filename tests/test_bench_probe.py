"""The bench's probe programme (``bench/programmes/``) stays a valid programme of the shipped kinds, with
names of its own: it is run by hand (bench/README.md) and must not rot between runs."""

from __future__ import annotations

from pathlib import Path

from rigctl.campaign.programme import load_programme

PROBE = Path(__file__).resolve().parents[1] / "bench" / "programmes" / "probe-other-parameters.yaml"


def test_the_probe_programme_loads_and_is_not_the_shipped_one() -> None:
    probe = load_programme(PROBE)
    shipped = load_programme()
    assert len(probe) == 10
    assert {c.kind for c in probe} <= {c.kind for c in shipped}
    assert not {c.name for c in probe} & {c.name for c in shipped}
