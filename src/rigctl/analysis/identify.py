"""Friction-law identification: which law μ(v) explains the measured adhesion against sliding velocity.

This is what the paper says the rig is for: telling the friction laws apart. For each law of
``rigctl.model.friction`` (constant, Kraft, Fingberg, Periard, Galton) we fit μ0 and the velocity scale
(``make_law(name, mu0, velocity_scale_mps)``) by least squares to samples (v_slide, μ_measured), and rank the
laws by BIC (the constant law has one parameter, the others two: a free scale must earn its place;
AIC's penalty is too small to stop a Periard law with a huge velocity scale from beating a true constant
law on noise).

Which samples: the creep force equals μ(v)·N only once the contact patch slides entirely; below that
(micro-slip, creepage under a few per mille) it is limited by Kalker's creep stiffness and says nothing about
μ(v). So only samples in the brake phase with creepage ≥ ``min_creepage`` (default 2 %, where the model's
saturation is within about 1 % of μN) and the roller above the stop speed are used.

Runs braked under anti-skid are refused (:class:`AntiskidRunError`) unless asked for: the controller holds
the creepage near the adhesion peak, so the few samples above ``min_creepage`` are its short excursions,
where the estimate's J·dω/dt term dominates and the sliding velocity hardly varies; a fit to them picks a
law with confidence and no warning, and it is the wrong one. Identify on runs braked without anti-skid
(``rigctl run M --controller none``, or a manoeuvre with ``antiskid.enabled: false``).

Measured adhesion: ``/rig/state`` ``adhesion_force_n`` (the estimator's F ≈ (T_brake − J_w·dω/dt)/r, both
wheels) over the normal force (both wheels). Sliding velocity: ``slide_velocity_mps``. With
``source="truth"`` the ground truth's ``mu`` against its ``slide_velocity_mps`` is fitted instead, to
validate the method itself.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from scipy import optimize

from rigctl.analysis.metrics import STOP_SPEED_MPS
from rigctl.base.errors import RigctlError
from rigctl.model.friction import make_law
from rigctl.runlog.reader import Run

PAPER_LAWS: tuple[str, ...] = ("constant", "kraft", "fingberg", "periard", "galton")
DEFAULT_MIN_CREEPAGE = 0.02
_SCALE_BOUNDS = (1e-3, 1e3)
_MU0_BOUNDS = (1e-4, 2.0)


@dataclass(frozen=True, slots=True)
class LawFit:
    law: str
    mu0: float
    velocity_scale_mps: float
    """NaN for the constant law (no velocity dependence)."""
    rms_residual: float
    max_abs_residual: float
    bic: float
    """Bayesian information criterion n·ln(RSS/n) + k·ln(n): lower is better; a free parameter must
    reduce the residual by more than noise does."""
    n_params: int


@dataclass(frozen=True, slots=True)
class ResidualBin:
    v_lo_mps: float
    v_hi_mps: float
    n: int
    mean_residual: float
    rms_residual: float


@dataclass(frozen=True, slots=True)
class Identification:
    best: str
    fits: list[LawFit]
    """Sorted by BIC, best first."""
    n_samples: int
    v_min_mps: float
    v_max_mps: float
    residuals: list[ResidualBin]
    """The best law's residuals (measured − law) by sliding-velocity bin."""

    def as_dict(self) -> dict[str, object]:
        return {
            "best": self.best,
            "n_samples": self.n_samples,
            "v_min_mps": self.v_min_mps,
            "v_max_mps": self.v_max_mps,
            "fits": [asdict(f) for f in self.fits],
            "residuals": [asdict(b) for b in self.residuals],
        }


def fit_law(name: str, v_mps: np.ndarray, mu: np.ndarray) -> LawFit:
    """Least-squares fit of one law's μ0 and velocity scale (log-parametrised, several starts)."""
    v = np.abs(np.asarray(v_mps, dtype=float))
    y = np.asarray(mu, dtype=float)
    if name == "constant":
        mu0 = float(np.mean(y))
        res = y - mu0
        return _fit_result(name, mu0, math.nan, res, 1)

    def residual(p: np.ndarray) -> np.ndarray:
        law = make_law(name, float(p[0]), float(math.exp(p[1])))
        return law.mu(v) - y

    lo = np.array([_MU0_BOUNDS[0], math.log(_SCALE_BOUNDS[0])])
    hi = np.array([_MU0_BOUNDS[1], math.log(_SCALE_BOUNDS[1])])
    mu_start = float(np.clip(np.max(y), _MU0_BOUNDS[0] * 2, _MU0_BOUNDS[1] / 2))
    best: optimize.OptimizeResult | None = None
    for log_scale in np.linspace(math.log(0.01), math.log(100.0), 9):
        sol = optimize.least_squares(residual, x0=[mu_start, log_scale], bounds=(lo, hi), method="trf")
        if best is None or sol.cost < best.cost:
            best = sol
    assert best is not None
    mu0, scale = float(best.x[0]), float(math.exp(best.x[1]))
    res = -residual(best.x)
    return _fit_result(name, mu0, scale, res, 2)


def _fit_result(name: str, mu0: float, scale: float, res: np.ndarray, k: int) -> LawFit:
    n = res.size
    rss = float(np.sum(res * res))
    bic = n * math.log(max(rss / n, 1e-300)) + k * math.log(n)
    return LawFit(name, mu0, scale, math.sqrt(rss / n), float(np.max(np.abs(res))), bic, k)


def identify_samples(
    v_mps: np.ndarray, mu: np.ndarray, laws: Sequence[str] = PAPER_LAWS, n_bins: int = 8
) -> Identification:
    """Fit every law to (v_slide, μ) samples and rank them by BIC."""
    v = np.abs(np.asarray(v_mps, dtype=float))
    y = np.asarray(mu, dtype=float)
    ok = np.isfinite(v) & np.isfinite(y)
    v, y = v[ok], y[ok]
    if v.size < 10:
        raise RigctlError(f"identify: only {v.size} usable samples (need at least 10 of full sliding)")
    fits = sorted((fit_law(name, v, y) for name in laws), key=lambda f: f.bic)
    best = fits[0]
    law = make_law(
        best.law, best.mu0, None if math.isnan(best.velocity_scale_mps) else best.velocity_scale_mps
    )
    res = y - law.mu(v)
    edges = np.linspace(float(v.min()), float(v.max()), n_bins + 1)
    bins: list[ResidualBin] = []
    idx = np.clip(np.searchsorted(edges, v, side="right") - 1, 0, n_bins - 1)
    for b in range(n_bins):
        sel = idx == b
        if np.any(sel):
            r = res[sel]
            bins.append(
                ResidualBin(
                    float(edges[b]),
                    float(edges[b + 1]),
                    int(sel.sum()),
                    float(r.mean()),
                    float(math.sqrt(np.mean(r * r))),
                )
            )
    return Identification(best.law, fits, int(v.size), float(v.min()), float(v.max()), bins)


def samples_from_run(
    run: Run,
    *,
    source: str = "measured",
    min_creepage: float = DEFAULT_MIN_CREEPAGE,
    normal_force: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(sliding velocity, μ) samples of full sliding from one run (see module doc)."""
    if source == "truth":
        cols = run.truth
        if not all(k in cols for k in ("mu", "slide_velocity_mps", "creepage")):
            raise RigctlError(f"{run.path}: /sim/truth lacks one of mu, slide_velocity_mps, creepage")
        sel = np.abs(cols["creepage"]) >= min_creepage
        return np.asarray(cols["slide_velocity_mps"])[sel], np.asarray(cols["mu"])[sel]
    cols = run.state
    needed = ("adhesion_force_n", "slide_velocity_mps", "creepage", "roller_speed_mps")
    missing = [k for k in needed if k not in cols]
    if missing:
        raise RigctlError(f"{run.path}: /rig/state lacks {', '.join(missing)}")
    n_force = normal_force if normal_force is not None else run.total_normal_force_n()
    if n_force is None:
        raise RigctlError(f"{run.path}: no normal force in the log; give --normal-force-n")
    sel = (np.abs(cols["creepage"]) >= min_creepage) & (cols["roller_speed_mps"] > STOP_SPEED_MPS)
    if "phase" in cols:
        sel &= np.asarray(cols["phase"]) == "brake"
    if "valid" in cols:
        sel &= np.asarray(cols["valid"], dtype=bool)
    return np.asarray(cols["slide_velocity_mps"])[sel], np.asarray(cols["adhesion_force_n"])[sel] / n_force


class AntiskidRunError(RigctlError):
    """A run braked under anti-skid was given to identify (see the module doc)."""


def antiskid_of(run: Run) -> str | None:
    """The anti-skid controller a run was braked with (summary, else the ``run`` metadata), None if none."""
    name = run.summary.get("controller")
    if name is None:
        name = run.metadata.get("run", {}).get("controller")
    if name is None or str(name) in ("none", ""):
        return None
    return str(name)


def identify_runs(
    runs: Sequence[Run],
    *,
    source: str = "measured",
    min_creepage: float = DEFAULT_MIN_CREEPAGE,
    normal_force: float | None = None,
    laws: Sequence[str] = PAPER_LAWS,
    allow_antiskid: bool = False,
) -> Identification:
    """Pool the full-sliding samples of every run and identify the law (runs should share one μ0).

    Raises AntiskidRunError for a run braked under anti-skid unless ``allow_antiskid``."""
    if not allow_antiskid:
        braked = [(r, c) for r in runs if (c := antiskid_of(r)) is not None]
        if braked:
            names = ", ".join(f"{r.path.name} ({c})" for r, c in braked)
            raise AntiskidRunError(
                f"identify: braked under anti-skid: {names}. The controller holds the creepage near the "
                "adhesion peak, so full sliding is barely observed and the fitted law would be wrong. Brake "
                "without it (`rigctl run M --controller none`) to identify the law, or pass --allow-antiskid "
                "to fit these runs anyway"
            )
    vs: list[np.ndarray] = []
    mus: list[np.ndarray] = []
    for run in runs:
        v, mu = samples_from_run(run, source=source, min_creepage=min_creepage, normal_force=normal_force)
        vs.append(v)
        mus.append(mu)
    return identify_samples(np.concatenate(vs), np.concatenate(mus), laws)
