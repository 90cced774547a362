"""Friction-law identification recovers the law and its parameters from data with known truth."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from rigctl.analysis.identify import PAPER_LAWS, identify_runs, identify_samples
from rigctl.base.errors import RigctlError
from rigctl.model.friction import DEFAULT_VELOCITY_SCALE_MPS, make_law
from rigctl.runlog.reader import read_run
from rigctl.runlog.synthetic import SyntheticRun, write_log

T0_NS = 1_700_000_000_000_000_000


@pytest.mark.parametrize("law", PAPER_LAWS)
@pytest.mark.parametrize(("mu0", "scale"), [(0.4, DEFAULT_VELOCITY_SCALE_MPS), (0.14, 1.0)])
def test_recovers_law_and_parameters_from_noisy_samples(law: str, mu0: float, scale: float) -> None:
    rng = np.random.default_rng(7)
    v = rng.uniform(0.01, 12.0, 1500)
    mu = make_law(law, mu0, scale).mu(v) + rng.normal(0.0, 0.01 * mu0, v.size)
    result = identify_samples(v, mu)
    assert result.best == law
    best = result.fits[0]
    assert best.mu0 == pytest.approx(mu0, rel=0.02)
    if law == "constant":
        assert math.isnan(best.velocity_scale_mps)
    else:
        assert best.velocity_scale_mps == pytest.approx(scale, rel=0.05)
    assert best.rms_residual == pytest.approx(0.01 * mu0, rel=0.1)  # the residual is the noise, no more
    assert [f.law for f in result.fits] != [] and len(result.fits) == len(PAPER_LAWS)
    assert sum(b.n for b in result.residuals) == v.size


def sliding_log(path: Path, law: str) -> SyntheticRun:
    # the wheel locks 0.2 s after brake application and slides on the roller from 11.8 m/s down to 0.2 m/s
    spec = SyntheticRun(v0_mps=12.0, decel_mps2=4.0, lock_from_s=0.05, lock_to_s=2.95, law=law, mu0=0.3)
    write_log(path, spec, T0_NS, frames=False)
    return spec


@pytest.mark.parametrize("law", ["kraft", "fingberg", "periard", "galton"])
def test_identifies_the_law_from_a_run_log(tmp_path: Path, law: str) -> None:
    sliding_log(tmp_path / "run.mcap", law)
    run = read_run(tmp_path / "run.mcap")
    for source in ("measured", "truth"):
        result = identify_runs([run], source=source)
        assert result.best == law
        assert result.fits[0].mu0 == pytest.approx(0.3, rel=1e-3)
        assert result.fits[0].velocity_scale_mps == pytest.approx(
            make_law(law, 0.3).velocity_scale_mps, rel=1e-3
        )
        assert result.v_max_mps > 11.0 and result.v_min_mps < 0.3


def test_identify_cli_json(
    tmp_path: Path, cli: Callable[[list[str]], int], capsys: pytest.CaptureFixture[str]
) -> None:
    sliding_log(tmp_path / "run.mcap", "galton")
    assert cli(["identify", str(tmp_path / "run.mcap"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["best"] == "galton" and out["fits"][0]["law"] == "galton"
    assert {"mu0", "velocity_scale_mps", "rms_residual", "max_abs_residual", "bic"} <= set(out["fits"][0])
    assert out["residuals"]
    assert cli(["identify", str(tmp_path / "run.mcap")]) == 0
    assert "galton" in capsys.readouterr().out


def test_identify_refuses_a_run_without_sliding(tmp_path: Path) -> None:
    write_log(tmp_path / "dry.mcap", SyntheticRun(), T0_NS, frames=False)
    with pytest.raises(RigctlError, match="usable samples"):
        identify_runs([read_run(tmp_path / "dry.mcap")])
