"""The pytest plugin of ``rigctl.testing`` (entry point ``pytest11``: installed rigctl loads it in any pytest).

Fixtures:

* ``rigctl_rig`` (session) — the rig configuration (``configs/rig.yaml``, or ``--rigctl-rig FILE``);
* ``rigctl_run`` — ``rigctl_run(manoeuvre, scenario=None, *, controller=None, params=None, seed=0,
  log=False)`` runs in lockstep in-process and returns a :class:`~rigctl.testing.RunOutcome` (``log=True``
  writes the MCAP into the test's ``tmp_path``);
* ``rigctl_cell`` — ``rigctl_cell(cell, controller="default", plant="stack")`` → a judged
  :class:`~rigctl.testing.CellOutcome`;
* ``rigctl_plot_dir`` — where failing assertions put their plots (``--rigctl-plots DIR``, else a temporary
  folder of the session); ``rigctl_assert_cell`` — :func:`~rigctl.testing.assert_cell_passes` writing there.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import pytest

from rigctl.campaign.bench import BenchCell
from rigctl.config import RigConfig, load_rig_config
from rigctl.testing.assertions import assert_cell_passes
from rigctl.testing.runs import CellOutcome, RunOutcome, ScenarioLike, run_cell, run_lockstep


def pytest_addoption(parser: pytest.Parser) -> None:
    g = parser.getgroup("rigctl", "rigctl (simulated braking rig)")
    g.addoption("--rigctl-plots", metavar="DIR", default=None, help="where failing rigctl assertions plot")
    g.addoption(
        "--rigctl-rig", metavar="FILE", default=None, help="rig configuration (default configs/rig.yaml)"
    )


@pytest.fixture(scope="session")
def rigctl_rig(pytestconfig: pytest.Config) -> RigConfig:
    return load_rig_config(pytestconfig.getoption("--rigctl-rig"))


@pytest.fixture(scope="session")
def rigctl_plot_dir(pytestconfig: pytest.Config, tmp_path_factory: pytest.TempPathFactory) -> Path:
    opt = pytestconfig.getoption("--rigctl-plots")
    if opt:
        p = Path(opt)
        p.mkdir(parents=True, exist_ok=True)
        return p
    return tmp_path_factory.mktemp("rigctl-plots")


@pytest.fixture
def rigctl_run(rigctl_rig: RigConfig, tmp_path: Path) -> Callable[..., RunOutcome]:
    def run(
        manoeuvre: Any,
        scenario: ScenarioLike = None,
        *,
        controller: str | None = None,
        params: Mapping[str, Any] | None = None,
        seed: int = 0,
        log: bool = False,
    ) -> RunOutcome:
        return run_lockstep(
            manoeuvre,
            scenario,
            controller=controller,
            params=params,
            seed=seed,
            rig=rigctl_rig,
            log_dir=tmp_path / "logs" if log else None,
        )

    return run


@pytest.fixture
def rigctl_cell() -> Callable[..., CellOutcome]:
    def run(cell: BenchCell, controller: str = "default", plant: str = "stack") -> CellOutcome:
        return run_cell(cell, controller, plant=plant)

    return run


@pytest.fixture
def rigctl_assert_cell(rigctl_plot_dir: Path) -> Callable[..., None]:
    def check(outcome: CellOutcome, **limits: Any) -> None:
        assert_cell_passes(outcome, plot_dir=rigctl_plot_dir, **limits)

    return check
