"""Wheel–roller contact: Hertz ellipse, Kalker's linear creepage coefficient f11, and the creep force (eq. 5).

Creep force per wheel (eq. 5 with only the longitudinal creepage, eq. 6 and 8)::

    u = f11 · ξ,   F = u / (1 + |u / (μ(v) N)|^n)^(1/n),   v = ξ · V

This is eq. 5's saturation written with the root 1/n so that F tends to μN for any exponent n (as printed,
the square root makes n = 2 the only exponent with that limit; n = 2 gives eq. 5 exactly).
Sign convention (eq. 6): ξ = (V_roller − V_wheel) / V_roller, positive when braking; F > 0 then pulls the
wheel forward (it opposes the brake) and holds the roller back.

Near standstill the creepage denominator is sqrt(V² + V_floor²) (``creepage_speed_floor_mps``), so the
force is a finite viscous coupling f11/V_floor there instead of a 0/0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rigctl.base.errors import ConfigError
from rigctl.model.friction import FrictionLaw

# scipy (the offline peak search of ``creep_peak``) is imported inside that function only: a run (the
# simulated plant sets up its constants with ``hertz_contact``) must not pay scipy's import time, which lands
# between the run log's creation and the loop's start. Hertz's elliptic integrals are computed here in plain
# math instead (the AGM; tests/model/test_contact.py holds them equal to scipy.special).

HERTZ_MAX_CURVATURE_RATIO = 1.0e7
"""Largest ratio of the two principal curvature sums that ``hertz_contact`` solves: its bracket on the
ellipse's axis ratio k ∈ [1e-4, 1) covers ratios up to ≈ 1.04e7 (a contact 10,000 times longer than wide)."""

# Kalker's C11 (Kalker 1967/1990, linear theory), columns ν = 0, 0.25, 0.5.
# Rows for g = a/b <= 1 (a along the rolling direction), g = 0.1 ... 1.0:
_C11_A_OVER_B = (
    (2.51, 3.31, 4.85),
    (2.59, 3.37, 4.81),
    (2.68, 3.44, 4.80),
    (2.78, 3.53, 4.82),
    (2.88, 3.62, 4.83),
    (2.98, 3.72, 4.91),
    (3.09, 3.81, 4.97),
    (3.19, 3.91, 5.05),
    (3.29, 4.01, 5.12),
    (3.40, 4.12, 5.20),
)
# Rows for g = b/a <= 1 (contact longer than wide), g = 0.1 ... 1.0:
_C11_B_OVER_A = (
    (10.7, 11.7, 12.9),
    (6.96, 7.78, 8.82),
    (5.57, 6.34, 7.34),
    (4.84, 5.57, 6.57),
    (4.37, 5.10, 6.11),
    (4.06, 4.78, 5.80),
    (3.82, 4.54, 5.58),
    (3.65, 4.36, 5.42),
    (3.51, 4.22, 5.30),
    (3.40, 4.12, 5.20),
)
_NU_COLUMNS = (0.0, 0.25, 0.5)


@dataclass(frozen=True)
class HertzContact:
    """Contact ellipse of one wheel on the roller: semi-axes a (rolling direction) and b (lateral)."""

    a_m: float
    b_m: float
    normal_force_n: float
    c11: float
    f11_n: float

    @property
    def a_over_b(self) -> float:
        return self.a_m / self.b_m


def kalker_c11(a_over_b: float, nu: float) -> float:
    """Kalker's dimensionless longitudinal creepage coefficient C11 at aspect a/b and Poisson ratio ν (table
    interpolation: linear in g, quadratic through the three ν columns)."""
    if a_over_b <= 1.0:
        table, g = _C11_A_OVER_B, max(a_over_b, 0.1)
    else:
        table, g = _C11_B_OVER_A, max(1.0 / a_over_b, 0.1)
    gs = np.linspace(0.1, 1.0, 10)
    cols = [float(np.interp(g, gs, [row[k] for row in table])) for k in range(3)]
    # Lagrange quadratic through ν = 0, 0.25, 0.5
    x0, x1, x2 = _NU_COLUMNS
    y0, y1, y2 = cols
    return (
        y0 * (nu - x1) * (nu - x2) / ((x0 - x1) * (x0 - x2))
        + y1 * (nu - x0) * (nu - x2) / ((x1 - x0) * (x1 - x2))
        + y2 * (nu - x0) * (nu - x1) / ((x2 - x0) * (x2 - x1))
    )


def ellipke(m: float) -> tuple[float, float]:
    """Complete elliptic integrals K(m) and E(m), parameter m = k² in [0, 1), by the arithmetic-geometric mean.

    a₀ = 1, b₀ = √(1−m), c₀² = m; K = π / (2 a_N), E = K (1 − Σ 2^(n−1) c_n²). Quadratic convergence: five
    or six rounds reach machine precision over the range ``hertz_contact`` uses (as ``scipy.special``'s
    ``ellipk``/``ellipe``, to ~1e-15 relative).
    """
    a, b = 1.0, math.sqrt(1.0 - m)
    total = 0.5 * m  # 2^(0-1) c_0²
    power = 0.5
    for _ in range(40):  # m = 1 − 1e-18 needs 8 rounds; the bound only guards against a rounding cycle
        if a - b <= 4e-16 * a:
            break
        c = 0.5 * (a - b)
        a, b = 0.5 * (a + b), math.sqrt(a * b)
        power *= 2.0
        total += power * c * c
    kk = math.pi / (2.0 * a)
    return kk, kk * (1.0 - total)


def _axis_ratio(curvature_ratio: float) -> float:
    """The Hertz ellipse's axis ratio k = minor/major for a curvature ratio > 1 (Johnson 4.39), by bisection.

    The residual (E/k² − K)/(K − E) − ratio falls monotonically in k on [1e-4, 1 − 1e-9]; 60 halvings bring
    the bracket below 1e-13 (the tolerance the scipy brentq used before gave).
    """
    lo, hi = 1e-4, 1.0 - 1e-9
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        kk, ee = ellipke(1.0 - mid * mid)
        if (ee / (mid * mid) - kk) / (kk - ee) > curvature_ratio:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-13:
            break
    return 0.5 * (lo + hi)


def curvature_sums(
    wheel_radius_m: float,
    roller_radius_m: float,
    wheel_transverse_radius_m: float | None,
    roller_crown_radius_m: float,
) -> tuple[float, float]:
    """Johnson's curvature sums (A along the rolling direction, B across it), 1/m."""
    big_a = 0.5 * (1.0 / wheel_radius_m + 1.0 / roller_radius_m)
    inv_rt = 0.0 if wheel_transverse_radius_m is None else 1.0 / wheel_transverse_radius_m
    return big_a, 0.5 * (inv_rt + 1.0 / roller_crown_radius_m)


def curvature_ratio(
    wheel_radius_m: float,
    roller_radius_m: float,
    wheel_transverse_radius_m: float | None,
    roller_crown_radius_m: float,
) -> float:
    """max(A, B) / min(A, B) >= 1: how elongated the Hertz ellipse is (checked against
    ``HERTZ_MAX_CURVATURE_RATIO`` when the rig config loads)."""
    big_a, big_b = curvature_sums(
        wheel_radius_m, roller_radius_m, wheel_transverse_radius_m, roller_crown_radius_m
    )
    return max(big_a, big_b) / min(big_a, big_b)


def hertz_contact(
    normal_force_n: float,
    wheel_radius_m: float,
    roller_radius_m: float,
    wheel_transverse_radius_m: float | None,
    roller_crown_radius_m: float,
    young_modulus_pa: float,
    poisson_ratio: float,
) -> HertzContact:
    """Hertz ellipse of a wheel (both bodies convex, same steel) and Kalker's f11 = G · a · b · C11.

    Curvature sums (Johnson's A, B): A = ½(1/r + 1/R) along the rolling direction, B = ½(1/r_t + 1/R_t)
    across it. With A < B the ellipse is longer in the rolling direction (a > b).
    """
    big_a, big_b = curvature_sums(
        wheel_radius_m, roller_radius_m, wheel_transverse_radius_m, roller_crown_radius_m
    )
    e_star = young_modulus_pa / (2.0 * (1.0 - poisson_ratio**2))
    shear = young_modulus_pa / (2.0 * (1.0 + poisson_ratio))
    n = max(normal_force_n, 0.0)
    # Johnson (Contact Mechanics, 4.39–4.40): with semi-axes major/minor and e² = 1 − (minor/major)²,
    # (A_major_dir / A_minor_dir) ratio; the smaller curvature lies along the major axis.
    lo, hi = min(big_a, big_b), max(big_a, big_b)
    ratio = hi / lo
    if not ratio <= HERTZ_MAX_CURVATURE_RATIO:
        raise ConfigError(
            f"plant.contact: curvature ratio {ratio:.3g} of wheel and roller is beyond the Hertz solution's "
            f"range ({HERTZ_MAX_CURVATURE_RATIO:g}): check the radii"
        )
    if ratio - 1.0 < 1e-9:
        major = (3.0 * n / (8.0 * lo * e_star)) ** (1.0 / 3.0)
        minor = major
    else:
        k = _axis_ratio(ratio)
        m = 1.0 - k * k
        kk, ee = ellipke(m)
        major = (3.0 * n * (kk - ee) / (2.0 * math.pi * lo * e_star * m)) ** (1.0 / 3.0)
        minor = k * major
    a, b = (major, minor) if big_a <= big_b else (minor, major)
    c11 = kalker_c11(a / b if b > 0 else 1.0, poisson_ratio)
    return HertzContact(a_m=a, b_m=b, normal_force_n=n, c11=c11, f11_n=shear * a * b * c11)


def creepage(wheel_speed_mps: float, roller_speed_mps: float, floor_mps: float) -> float:
    """Longitudinal creepage, eq. 6/8: (V_roller − V_wheel)/sqrt(V_roller² + floor²); braking > 0."""
    return (roller_speed_mps - wheel_speed_mps) / math.sqrt(
        roller_speed_mps * roller_speed_mps + floor_mps * floor_mps
    )


def saturated_force(u_n: float, limit_n: float, n: float) -> float:
    """u / (1 + |u/limit|^n)^(1/n): linear f11·ξ for small ξ, saturating at ±limit (eq. 5)."""
    if limit_n <= 0.0:
        return 0.0
    ratio = abs(u_n / limit_n)
    if ratio >= 1e8:  # fully saturated; also keeps ratio**n from overflowing
        return math.copysign(limit_n, u_n)
    return u_n / (1.0 + ratio**n) ** (1.0 / n)


def creep_force(
    xi: float, v_slide_mps: float, f11_n: float, normal_force_n: float, law: FrictionLaw, n: float
) -> float:
    """Creep force per wheel (N) at creepage ``xi`` and sliding velocity ``v_slide_mps`` (eq. 5)."""
    return saturated_force(f11_n * xi, law.mu_scalar(v_slide_mps) * normal_force_n, n)


def creep_force_array(
    xi: np.ndarray,
    speed_mps: float | np.ndarray,
    f11_n: float,
    normal_force_n: float,
    law: FrictionLaw,
    n: float,
) -> np.ndarray:
    """Vectorised creep force on the steady-rolling curve (v = ξ·V)."""
    xi = np.asarray(xi, dtype=float)
    mu_n = law.mu(xi * speed_mps) * normal_force_n
    u = f11_n * xi
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.abs(u / mu_n) ** n
        out = u / (1.0 + q) ** (1.0 / n)
    return np.where(mu_n > 0.0, out, 0.0)


@dataclass(frozen=True)
class CreepPeak:
    """The maximum of the creep-force curve F(ξ) at one rolling speed (the optimal adhesion condition)."""

    creepage: float
    force_n: float
    mu: float
    force_ratio: float
    """F / (μ(v) N) at the peak, μ evaluated at the peak's sliding velocity (the paper's F_ξ/μN)."""


def creep_peak(
    speed_mps: float, f11_n: float, normal_force_n: float, law: FrictionLaw, n: float, xi_max: float = 0.5
) -> CreepPeak:
    """Peak of F(ξ) at rolling speed V, ξ in (0, xi_max]. For a law that never falls (constant), the curve
    rises monotonically and the 'peak' is its supremum μ0·N, reached at ξ → ∞: we report ξ where F reaches
    99 % of μ0·N instead (the paper's F/μN = 0.99 convention for the non-falling laws)."""
    if normal_force_n <= 0.0 or law.mu0 <= 0.0:
        return CreepPeak(0.0, 0.0, law.mu0, 0.0)
    from scipy import optimize

    def neg(lx: float) -> float:
        xi = math.exp(lx)
        return -creep_force(xi, xi * speed_mps, f11_n, normal_force_n, law, n)

    # coarse log grid, then bounded refinement around the best grid point
    grid = np.exp(np.linspace(math.log(1e-6), math.log(xi_max), 200))
    vals = creep_force_array(grid, speed_mps, f11_n, normal_force_n, law, n)
    i = int(np.argmax(vals))
    if i == len(grid) - 1:
        # monotone on the range: no interior peak (non-falling law) -> 99 % of the supremum
        target = 0.99 * law.mu_scalar(0.0) * normal_force_n
        lo = math.log(grid[0])
        xi = math.exp(optimize.brentq(lambda lx: -neg(lx) - target, lo, math.log(xi_max)))
    else:
        lo = math.log(grid[max(i - 1, 0)])
        hi = math.log(grid[min(i + 1, len(grid) - 1)])
        res = optimize.minimize_scalar(neg, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10})
        xi = math.exp(float(res.x))
    f = creep_force(xi, xi * speed_mps, f11_n, normal_force_n, law, n)
    mu = law.mu_scalar(xi * speed_mps)
    return CreepPeak(creepage=xi, force_n=f, mu=mu, force_ratio=f / (mu * normal_force_n) if mu > 0 else 0.0)
