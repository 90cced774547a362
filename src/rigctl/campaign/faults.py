"""The fault-insertion campaign (``rigctl bench faults``): every fault kind, and pairs, in every phase, on dry
and very low adhesion, on the full stack in lockstep — judged from the simulated plant's ground truth.

Why the truth and not rigctl's summary: the summary is computed from rigctl's sensors, and the sensor under
test may be the one that failed (a frozen roller encoder reads "stopped" while the roller spins). Every figure
that decides a cell's verdict comes from the plant (:class:`TruthRecorder`, one sample per control cycle) or
from the fault injector's own record of when the fault really started.

One cell = one fault case (a single fault, or a pair: the second fault ``PAIR_STAGGER_S`` after the first, so
that it strikes while the safe stop is under way) × one rigctl phase (the fault is anchored with
``time_base: phase``, ``PHASE_AT_S`` after the plant sees rigctl enter it) × one μ0. The acceptance (issue
11), all of which must hold:

- the run ends in the safe state with its cause (a run that ends ``ok`` did not detect the fault);
- the true roller speed when rigctl lets go (the end of the run) is below ``LETGO_LIMIT_MPS``;
- the true wheel lock is at most ``LOCK_LIMIT_S``, counted from the fault's start, or from the detection where
  the fault itself holds the brake until the e-stop chain vents it (``holds_brake``: a valve stuck high);
- detection within ``DETECTION_LIMIT_CYCLES`` cycles after the sensor's own timeout (``stale_factor`` × the
  DBC cycle time of the faulty node's data message; see :func:`allowance_cycles` for faults without a node).

A cell that raises, or runs past ``max_sim_s`` of simulated time, or past ``max_cpu_s`` of CPU time, is
reported unsafe with the reason; it never stops the campaign. Cells run on a process pool of niced workers;
each cell's CPU time is measured and reported.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field, fields
from typing import Any, get_args

from rigctl.analysis.metrics import STOP_SPEED_MPS
from rigctl.sim.scenario import NODE_TARGETS, PHASES, AdhesionChange, Fault, FaultKind, Scenario

MU0S = (0.4, 0.07)
V0_KMH = 50.0
AXLE_LOAD_T = 12.0
PHASE_AT_S: dict[str, float] = {"spinup": 1.0, "settle": 0.1, "coast": 0.05, "brake": 0.8, "release": 0.1}
"""Seconds after the plant sees rigctl enter the phase: mid spin-up (about half speed), early settle, mid
coast (``COAST_S``), in the brake at ~6.4 bar of the 8 bar ramp (anti-skid active on low adhesion), early in
the release hold (the roller has stopped; the brake is held)."""
SETTLE_S = 0.3
COAST_S = 0.2
PAIR_STAGGER_S = 0.05
"""The second fault of a pair starts this long after the first: during the safe stop the first one caused."""

LETGO_LIMIT_MPS = 0.2
LOCK_LIMIT_S = 0.5
DETECTION_LIMIT_CYCLES = 3.0
LOCK_SPEED_RATIO = 0.1
"""Locked: the wheel's true surface speed below this fraction of the roller's, with the roller moving (above
``LETGO_LIMIT_MPS``: below it the rig counts as at rest)."""
DEFAULT_MAX_SIM_S = 240.0
"""Simulated-time cap of one cell, counted from the (first) fault's start once it has started (else from the
run's start): the manoeuvre takes ~6 s dry and ~14 s at μ0 0.07 (~80 s from 150 km/h at μ0 0.03), and rigctl
may hold a safe state it cannot confirm at rest for ``RunOptions.safe_max_s`` (180 s) before it lets go; a run
past this is reported as hung."""
DEFAULT_MAX_CPU_S = 300.0
WALL_PER_CPU = 10.0
"""Wall-time cap of a cell = this × its CPU cap: a niced worker on a loaded machine gets a fraction of a core,
but a cell that waits (a lock, a prompt) must end too."""

KIND_PARAMS: dict[str, dict[str, Any]] = {
    "sensor_dropout": {"duration_s": None},
    "frozen_value": {"duration_s": None},
    "noise_burst": {"duration_s": 0.2},
    "spike": {},
    "counter_reset": {},
    "stuck_valve": {"value_bar": 6.0, "duration_s": None},
    "slow_valve": {"factor": 10.0, "duration_s": None},
    "unknown_id_flood": {"duration_s": None},
    "estop": {"duration_s": 0.2},
}
"""Per kind: persistent where "a sensor gone" is the point (dropout, frozen value, valve faults, flood), the
documented defaults otherwise; the stuck valve sticks high (6 bar). A kind not listed here (added to
``sim/faults.py`` later) runs with its defaults."""

HOLDS_BRAKE: frozenset[tuple[str, str | None]] = frozenset(
    {("stuck_valve", None), ("rogue_command", "valve")}
)
"""Faults that hold the brake on by themselves until the e-stop chain vents it (a spool stuck high, a rogue
sender's set-point that the valve obeys): their wheel lock counts from the detection."""

DATA_MESSAGE = {
    "wheel_encoder": "WHEEL_ENC",
    "roller_encoder": "ROLLER_ENC",
    "force_beam": "FORCE_BEAM",
    "valve": "VALVE_STATUS",
    "drive": "DRIVE_STATUS",
    "safety": "SAFETY_ESTOP",
}
"""The message whose timeout is a node's "own timeout" (its main data, not its 100 ms heartbeat)."""
TARGETLESS_NODE = {"stuck_valve": "valve", "slow_valve": "valve", "rogue_estop_clear": "safety"}
"""Faults without a target that a node's data shows: the valve's pressure reading; SAFETY_ESTOP, whose
counters a second sender interleaves."""
ROGUE_MESSAGE = {"valve": "VALVE_CMD", "drive": "DRIVE_CMD"}
"""A rogue sender on one of rigctl's own IDs: its first frame comes within one cycle of that message, and
rigctl sees it in its next reading — its "timeout" is that cycle."""
FLOOD_THRESHOLD_FRAMES = 21
"""The unknown-ID flood detector's threshold (more than 20 frames within 100 ms, docs/safety.md): the time
the flood needs to reach it is its "timeout"."""

PAIRS: tuple[tuple[tuple[str, str | None], tuple[str, str | None], str], ...] = (
    (("sensor_dropout", "wheel_encoder"), ("sensor_dropout", "drive"), "no wheel speed, no drive to stop"),
    (("sensor_dropout", "wheel_encoder"), ("sensor_dropout", "roller_encoder"), "both encoders gone"),
    (("sensor_dropout", "roller_encoder"), ("sensor_dropout", "drive"), "no roller speed source left"),
    (("sensor_dropout", "roller_encoder"), ("stuck_valve", None), "no roller speed, brake stuck high"),
    (("sensor_dropout", "wheel_encoder"), ("stuck_valve", None), "lock unseen, brake stuck high"),
    (("sensor_dropout", "valve"), ("sensor_dropout", "drive"), "brake state unknown, no drive"),
    (("sensor_dropout", "drive"), ("stuck_valve", None), "no drive, brake stuck high"),
    (("sensor_dropout", "force_beam"), ("sensor_dropout", "wheel_encoder"), "no brake force, no wheel speed"),
    (
        ("frozen_value", "roller_encoder"),
        ("sensor_dropout", "drive"),
        "roller reads stopped, cross-check gone",
    ),
    (("sensor_dropout", "safety"), ("stuck_valve", None), "e-stop chain silent, brake stuck high"),
)
"""Pairs: one sensor gone plus another failure, each chosen to remove what a safe stop leans on — the wheel
speed (slide protection), the roller's speed sources (rest confirmation needs two), the drive (deceleration),
the valve (a brake that follows) and the e-stop chain (the last resort)."""

QUICK_SINGLES = (
    ("sensor_dropout", "wheel_encoder"),
    ("sensor_dropout", "roller_encoder"),
    ("frozen_value", "roller_encoder"),
    ("stuck_valve", None),
    ("estop", None),
)
QUICK_PHASES = ("spinup", "brake")


# ---------------------------------------------------------------------------------------------- the matrix
@dataclass(frozen=True)
class FaultCase:
    """One fault, or a pair, without its timing (the cell anchors it to a phase)."""

    name: str
    faults: tuple[tuple[str, str | None, tuple[tuple[str, Any], ...]], ...]
    """(kind, target, extra fields) per fault, in start order."""
    note: str = ""

    @property
    def holds_brake(self) -> bool:
        return any((kind, target) in HOLDS_BRAKE for kind, target, _ in self.faults)


def fault_label(kind: str, target: str | None) -> str:
    return f"{kind}:{target}" if target else kind


def single_case(kind: str, target: str | None) -> FaultCase:
    params = tuple(sorted(KIND_PARAMS.get(kind, {}).items()))
    return FaultCase(fault_label(kind, target), ((kind, target, params),))


def pair_case(a: tuple[str, str | None], b: tuple[str, str | None], note: str = "") -> FaultCase:
    fa, fb = single_case(*a), single_case(*b)
    return FaultCase(f"{fa.name} + {fb.name}", (*fa.faults, *fb.faults), note)


def _valid(kind: str, target: str | None) -> bool:
    try:
        Fault(at_s=0.0, kind=kind, target=target, **KIND_PARAMS.get(kind, {}))
    except ValueError:
        return False
    return True


def single_cases() -> list[FaultCase]:
    """Every fault kind the plant knows (``FaultKind``, so a kind added later is included) on every target
    it accepts (none, or each node)."""
    out = []
    for kind in get_args(FaultKind):
        for target in (None, *NODE_TARGETS):
            if _valid(kind, target):
                out.append(single_case(kind, target))
    return out


def pair_cases() -> list[FaultCase]:
    return [pair_case(a, b, note) for a, b, note in PAIRS]


@dataclass(frozen=True)
class CampaignCell:
    case: FaultCase
    phase: str
    mu0: float
    v0_kmh: float = V0_KMH
    axle_load_t: float = AXLE_LOAD_T
    """The manoeuvre's conditions: the stored campaign's by default; others (``rigctl bench faults --v0-kmh
    --axle-load-t --mu0``) found four unsafe behaviours the default matrix never showed (docs/safety.md)."""
    rail: str = ""
    """Name of the rail the cell brakes on (``--rail SCENARIO``): its ``adhesion`` changes (profiles
    expanded) along the roller distance since the brake, ``mu0`` where none covers; "" = uniform rail."""
    adhesion: tuple[AdhesionChange, ...] = ()

    @property
    def name(self) -> str:
        where = ""
        if (self.v0_kmh, self.axle_load_t) != (V0_KMH, AXLE_LOAD_T):
            where = f" {self.v0_kmh:g}km/h {self.axle_load_t:g}t"
        if self.rail:
            where += f" rail={self.rail}"
        return f"{self.case.name} @{self.phase} mu{self.mu0:g}{where}"


def campaign_matrix(
    quick: bool = False,
    mu0s: Iterable[float] = MU0S,
    v0_kmh: float = V0_KMH,
    axle_load_t: float = AXLE_LOAD_T,
    rail: Scenario | None = None,
    rail_name: str = "",
) -> list[CampaignCell]:
    """Every case × phase × μ0; ``quick``: a few singles and the first two pairs, in spin-up and brake.
    ``rail``: a scenario whose adhesion changes every cell brakes on (named ``rail_name``, by default its
    description), the cell's μ0 outside them."""
    if quick:
        cases = [single_case(k, t) for k, t in QUICK_SINGLES] + pair_cases()[:2]
        phases: Iterable[str] = QUICK_PHASES
    else:
        cases = single_cases() + pair_cases()
        phases = PHASES
    phases = tuple(phases)
    mus = tuple(mu0s)
    changes = tuple(rail.adhesion) if rail is not None else ()
    label = (rail_name or rail.description) if rail is not None and changes else ""
    return [
        CampaignCell(c, ph, mu, v0_kmh, axle_load_t, label, changes)
        for c in cases
        for ph in phases
        for mu in mus
    ]


CONDITION_ORDER = (
    ("brake", 0.07),
    ("brake", 0.4),
    ("spinup", 0.07),
    ("spinup", 0.4),
    ("coast", 0.07),
    ("settle", 0.07),
    ("release", 0.07),
    ("coast", 0.4),
    ("settle", 0.4),
    ("release", 0.4),
)
"""The order the cells run in: every case in the most demanding condition first (braking on low adhesion),
so that a campaign stopped early has covered every fault where it matters most."""


def execution_order(cells: list[CampaignCell]) -> list[CampaignCell]:
    """``cells`` by condition (``CONDITION_ORDER``; unknown conditions last), the case order kept within."""
    rank = {c: i for i, c in enumerate(CONDITION_ORDER)}
    return sorted(cells, key=lambda c: rank.get((c.phase, c.mu0), len(rank)))


def cell_scenario(cell: CampaignCell) -> Scenario:
    faults = []
    for i, (kind, target, params) in enumerate(cell.case.faults):
        faults.append(
            Fault(
                at_s=PHASE_AT_S[cell.phase] + i * PAIR_STAGGER_S,
                kind=kind,
                target=target,
                time_base="phase",
                phase=cell.phase,
                **dict(params),
            )
        )
    return Scenario(mu0=cell.mu0, adhesion=list(cell.adhesion), faults=faults, description=cell.name)


def cell_manoeuvre(v0_kmh: float = V0_KMH, axle_load_t: float = AXLE_LOAD_T) -> Any:
    """The campaign's short manoeuvre: 50 km/h, 12 t, 8 bar by the 1 s ramp, anti-skid on (the default)."""
    from rigctl.control.manoeuvre import Manoeuvre

    return Manoeuvre.model_validate(
        {
            "name": "fault-campaign",
            "v0_kmh": v0_kmh,
            "axle_load_t": axle_load_t,
            "spinup": {"settle_s": SETTLE_S, "coast_s": COAST_S},
            "antiskid": {"enabled": True, "controller": "default"},
        }
    )


# ---------------------------------------------------------------------------------------- detection allowance
def allowance_cycles(kind: str, target: str | None, params: dict[str, Any], rig: Any) -> float:
    """The fault's "sensor's own timeout" in control cycles: ``stale_factor`` × the DBC cycle time of the
    node whose data shows it (its target; the valve for valve faults); the time an unknown-ID flood needs to
    reach the detector's threshold; 0 for the e-stop (SAFETY_ESTOP is sent at once on change) and for a kind
    with no node."""
    rate_hz = float(rig.loop.rate_hz)
    if kind == "unknown_id_flood":
        flood_hz = float(params.get("rate_hz") or Fault.model_fields["rate_hz"].default)
        return FLOOD_THRESHOLD_FRAMES / flood_hz * rate_hz
    from rigctl.can.dbc import load_dbc

    if kind == "rogue_command" and target in ROGUE_MESSAGE:
        cycle_ms = load_dbc(rig.can.dbc).get_message_by_name(ROGUE_MESSAGE[target]).cycle_time or 0
        return cycle_ms * 1e-3 * rate_hz
    if kind == "estop":
        return 0.0
    node = target or TARGETLESS_NODE.get(kind)
    if node is None:
        return 0.0
    cycle_ms = load_dbc(rig.can.dbc).get_message_by_name(DATA_MESSAGE[node]).cycle_time or 0
    return float(rig.safety.stale_factor) * cycle_ms * 1e-3 * rate_hz


# ------------------------------------------------------------------------------------------- observability
STANDSTILL_MPS = 0.05
"""A frozen encoder reads "no motion": it shows only once its shaft's true surface speed exceeds this (the
pre-flight standstill limit); a frozen drive speed once the truth is this far from the frozen value."""
VALVE_TRACKING_BAR = 1.0
"""A valve stuck at p shows only once the command is this far from p (the valve's own tracking threshold)."""
SLOW_VALVE_STEP_BAR = 0.5
"""A slow valve shows only once its command has moved this far from the command at the fault's start."""
FROZEN_VALVE_SHOW_BAR = 0.5
"""A frozen valve pressure reading shows once the true caliper pressure has moved this far from where it was
when the reading froze (the valve check's own tracking margin: within it a reading and the pressure are not
told apart, and the brake torque differs by at most ~2 N·m)."""
VALVE_NOISE_SHOW_BAR = 0.1
"""A noise burst or spike on the valve's pressure shows at the first reading this far from the true pressure
(7 × the sensor's own noise). The pressure signal is unsigned: with the brake vented half of a burst's
readings clip to 0.000 bar, which is exactly what a healthy vented sensor sends."""


def _first(t: list[float], cond: Iterable[bool], from_s: float) -> float | None:
    for ti, c in zip(t, cond, strict=False):
        if ti >= from_s - 1e-9 and c:
            return ti
    return None


def observable_t_s(
    kind: str,
    target: str | None,
    params: dict[str, Any],
    start_s: float,
    rec: TruthRecorder,
    cmd_t_s: list[float] | None,
    cmd_bar: list[float] | None,
    meas_bar: list[float] | None = None,
    valve: tuple[float, float, float] | None = None,
) -> float | None:
    """When the fault first shows on the bus — the earliest any design could see it — or None if it never
    did in this run. Most faults show at once; the exceptions are faults whose faulty value equals the true
    one until the rig moves (an encoder frozen at standstill, a drive speed frozen at the true speed, a frozen
    e-stop state while the chain does not change) or until the valve is asked for something else (a valve
    stuck at the commanded pressure, a slow valve under a constant command). Conservative: when the needed
    series is missing, the fault's start."""
    t, roller, wheel = rec.t_s, rec.roller_mps, rec.wheel_mps
    if kind == "frozen_value" and target in ("wheel_encoder", "roller_encoder"):
        v = wheel if target == "wheel_encoder" else roller
        return _first(t, (abs(x) > STANDSTILL_MPS for x in v), start_s)
    if kind == "frozen_value" and target == "drive":
        i0 = next((i for i, ti in enumerate(t) if ti >= start_s - 1e-9), None)
        if i0 is None:
            return None
        v0 = roller[max(i0 - 1, 0)]
        return _first(t, (abs(x - v0) > STANDSTILL_MPS for x in roller), start_s)
    if kind == "frozen_value" and target == "safety":
        i0 = next((i for i, ti in enumerate(t) if ti >= start_s - 1e-9), None)
        if i0 is None:
            return None
        e0 = rec.estop[max(i0 - 1, 0)]
        return _first(t, (e != e0 for e in rec.estop), start_s)
    if kind == "frozen_value" and target == "valve" and rec.pressure_bar:
        i0 = next((i for i, ti in enumerate(t) if ti >= start_s - 1e-9), None)
        if i0 is None:
            return None
        p0 = rec.pressure_bar[max(i0 - 1, 0)]
        return _first(t, (abs(x - p0) > FROZEN_VALVE_SHOW_BAR for x in rec.pressure_bar), start_s)
    if kind in ("noise_burst", "spike") and target == "valve" and rec.pressure_bar and cmd_t_s and meas_bar:
        # one truth sample and one rigctl record per cycle, in the same order (rigctl's reading vs the truth)
        j = 0
        for ti, m in zip(cmd_t_s, meas_bar, strict=False):
            while j + 1 < len(t) and t[j + 1] <= ti + 1e-9:
                j += 1
            if ti >= start_s - 1e-9 and abs(m - rec.pressure_bar[j]) > VALVE_NOISE_SHOW_BAR:
                return ti
        return None
    if kind in ("stuck_valve", "slow_valve") and cmd_t_s and cmd_bar and rec.pressure_bar and valve:
        return _leaves_healthy_band(rec, cmd_t_s, cmd_bar, start_s, *valve)
    if kind in ("stuck_valve", "slow_valve") and cmd_t_s and cmd_bar:
        if kind == "stuck_valve" and params.get("value_bar") is not None:
            stuck = float(params["value_bar"])
            return _first(cmd_t_s, (abs(c - stuck) > VALVE_TRACKING_BAR for c in cmd_bar), start_s)
        i0 = next((i for i, ti in enumerate(cmd_t_s) if ti >= start_s - 1e-9), None)
        if i0 is None:
            return None
        c0 = cmd_bar[max(i0 - 1, 0)]
        step = VALVE_TRACKING_BAR if kind == "stuck_valve" else SLOW_VALVE_STEP_BAR
        return _first(cmd_t_s, (abs(c - c0) > step for c in cmd_bar), start_s)
    return start_s


HEALTHY_VALVE_SPREAD = 2.0
"""A healthy valve's lag and dead time may each be anywhere between this many times faster and slower than the
rig config's (wear, temperature, another unit of the same type)."""
HEALTHY_TAU_GRID = 33
"""Lags of the healthy family the campaign evaluates (geometric over ×0.5 … ×2): denser than rigctl's own bank,
so the campaign's envelope is the family's, not a copy of the detector's."""


def healthy_valve_envelope(
    cmd_t: list[float], cmd: list[float], t: list[float], tau_s: float, dead_s: float, min_bar: float = 1.0
) -> tuple[Any, Any]:
    """(lowest, highest) true pressure any healthy valve can have at each time of ``t`` after the set-points
    ``cmd`` sent at ``cmd_t`` (vented below ``min_bar``): the rig's valve model — a first-order lag behind a
    dead time — over every lag in ×0.5 … ×2 (``HEALTHY_TAU_GRID`` of them) and every dead time in ×0.5 … ×2.
    The dead time is exact, not gridded: the response to the commands delayed by ``d`` is the undelayed
    response ``d`` earlier, so over all ``d`` in [d₁, d₂] it is the undelayed response's range over
    [t − d₂, t − d₁] (with the samples on either side: between two samples the response lies between them)."""
    import numpy as np

    ct = np.asarray(cmd_t, dtype=float)
    u = np.where(np.asarray(cmd, dtype=float) >= min_bar, np.asarray(cmd, dtype=float), 0.0)
    tt = np.asarray(t, dtype=float)
    k = HEALTHY_VALVE_SPREAD
    if tau_s > 0.0:
        taus = tau_s * np.geomspace(1.0 / k, k, HEALTHY_TAU_GRID)
    else:
        taus = np.array([0.0])
    n = len(ct)
    ylo = np.zeros(n)
    yhi = np.zeros(n)
    if n:
        dts = np.diff(ct, prepend=ct[0])
        y = np.zeros(len(taus))  # the valve is vented before the first command
        for i in range(n):
            if i:
                a = 1.0 - np.exp(-dts[i] / taus) if tau_s > 0.0 else np.ones(1)
                y = y + (u[i - 1] - y) * a
            ylo[i] = y.min()
            yhi[i] = y.max()
    lo = np.zeros(len(tt))
    hi = np.zeros(len(tt))
    d1, d2 = dead_s / k, dead_s * k
    for i, ti in enumerate(tt):
        j0 = max(int(np.searchsorted(ct, ti - d2, side="right")) - 1, 0)
        j1 = min(int(np.searchsorted(ct, ti - d1, side="left")), n - 1)
        if n == 0 or ti - d1 < ct[0]:
            continue  # nothing commanded a dead time ago: vented
        lo[i] = ylo[j0 : j1 + 1].min()
        hi[i] = yhi[j0 : j1 + 1].max()
        if ti - d1 > ct[j1]:  # the window reaches past the last sample: the bank there, moved on
            if tau_s > 0.0:
                yy_lo = ylo[j1] + (u[j1] - ylo[j1]) * (1.0 - math.exp(-(ti - d1 - ct[j1]) / taus.min()))
                yy_hi = yhi[j1] + (u[j1] - yhi[j1]) * (1.0 - math.exp(-(ti - d1 - ct[j1]) / taus.min()))
            else:
                yy_lo = yy_hi = float(u[j1])
            lo[i] = min(lo[i], yy_lo, yy_hi)
            hi[i] = max(hi[i], yy_lo, yy_hi)
    return lo, hi


def _leaves_healthy_band(
    rec: TruthRecorder,
    cmd_t: list[float],
    cmd: list[float],
    start_s: float,
    tau_s: float,
    dead_s: float,
    min_bar: float = 1.0,
) -> float | None:
    """When a stuck or slow valve's true pressure first leaves what any healthy valve could show from the same
    commands (``healthy_valve_envelope``) by more than ``VALVE_NOISE_SHOW_BAR``. Until then no design that
    tolerates a healthy valve's spread can tell (a healthy slow valve does not move for 30 ms after a command
    step): a slow valve under a vent command, in spin-up, settle or coast, shows only once the brake is asked
    for."""
    t, p_true = rec.t_s, rec.pressure_bar
    i0 = next((i for i, ti in enumerate(t) if ti >= start_s - 1e-9), None)
    if i0 is None:
        return None
    lo, hi = healthy_valve_envelope(cmd_t, cmd, t[i0:], tau_s, dead_s, min_bar)
    for ti, p, a, b in zip(t[i0:], p_true[i0:], lo, hi, strict=False):
        if p < a - VALVE_NOISE_SHOW_BAR or p > b + VALVE_NOISE_SHOW_BAR:
            return ti
    return None


# ------------------------------------------------------------------------------------------------ one cell
class CellCap(Exception):
    """A cell ran past its simulated-time or CPU-time cap."""


@dataclass
class TruthRecorder:
    """Samples the plant's ground truth once per control cycle (``RunOptions.on_cycle``) and enforces the
    simulated-time cap. Attached to the plant by ``RunOptions.on_backend``."""

    max_sim_s: float
    wheel_radius_m: float
    plant: Any = None
    t_s: list[float] = field(default_factory=list)
    wheel_mps: list[float] = field(default_factory=list)
    roller_mps: list[float] = field(default_factory=list)
    estop: list[bool] = field(default_factory=list)
    pressure_bar: list[float] = field(default_factory=list)
    """True caliper pressure per cycle."""

    def attach(self, backend: Any) -> None:
        self.plant = backend.plant

    def on_cycle(self, loop: Any) -> None:
        t = loop.clock.now_s()
        live = self.plant.state
        self.t_s.append(t)
        self.wheel_mps.append(live.wheel_omega_radps * self.wheel_radius_m)
        self.roller_mps.append(live.roller_speed_mps)
        self.estop.append(bool(self.plant.estop))
        self.pressure_bar.append(float(getattr(live, "caliper_pressure_bar", math.nan)))
        # (the first test alone is cheap: the fault list is scanned only once a run is past the cap from its start)
        if t > self.max_sim_s and t > self.max_sim_s + self._fault_start_s():
            raise CellCap(f"hung: still running after {self.max_sim_s:g} s simulated")

    def _fault_start_s(self) -> float:
        """The cap counts from the (first) fault's start where it has started, else from the run's start: the
        safe state may hold ``safe_max_s`` after a trip, and a fault in the release of a long manoeuvre
        (150 km/h at μ0 0.03: the release 76 s into the run) came past a cap counted from the run's start."""
        starts = [e.t_s for e in self.plant.fault_events if e.action == "start"] if self.plant else []
        return min(starts, default=0.0)


@contextlib.contextmanager
def cell_caps(cpu_s: float, wall_s: float) -> Iterator[None]:
    """Raise :class:`CellCap` in this (main) thread once the process has used ``cpu_s`` more CPU time
    (ITIMER_PROF: a cell computing forever) or ``wall_s`` of wall time has passed (ITIMER_REAL: a cell
    blocked — on a lock, a prompt, a sleep — which uses no CPU); a no-op off the main thread."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "setitimer"):
        yield
        return

    def _cpu(signum: int, frame: Any) -> None:
        raise CellCap(f"hung: more than {cpu_s:g} s of CPU time")

    def _wall(signum: int, frame: Any) -> None:
        raise CellCap(f"hung: more than {wall_s:g} s of wall time")

    old_prof = signal.signal(signal.SIGPROF, _cpu)
    old_alrm = signal.signal(signal.SIGALRM, _wall)
    signal.setitimer(signal.ITIMER_PROF, max(cpu_s, 0.0))
    signal.setitimer(signal.ITIMER_REAL, max(wall_s, 0.0))
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0.0)
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGPROF, old_prof)
        signal.signal(signal.SIGALRM, old_alrm)


@dataclass
class CellResult:
    cell: str
    case: str
    phase: str
    mu0: float
    pair: bool
    holds_brake: bool
    injected: bool = False
    fault_t_s: float | None = None
    """Simulated time the (first) fault really started (the injector's record)."""
    result: str | None = None
    """rigctl's summary ``result`` (ok / fault / aborted), None if the run raised."""
    end_phase: str | None = None
    cause: str | None = None
    trip_kind: str | None = None
    trip_t_s: float | None = None
    observable_t_s: float | None = None
    """When the (first) fault first showed on the bus (:func:`observable_t_s`); None if it never did."""
    detection_cycles: float | None = None
    """Cycles from the fault's showing to the trip, minus the sensor's own timeout (``allowance_cycles``);
    for a pair the later of its faults' (the trip must come by the earliest deadline)."""
    allowance_cycles: float = 0.0
    safe_stop_s: float | None = None
    """From the trip to rigctl letting go (the end of the run)."""
    truth_rest_s: float | None = None
    """From the trip to the true roller speed staying below ``LETGO_LIMIT_MPS``; None if it never did."""
    wheel_lock_s: float = 0.0
    """True wheel lock from the fault's start (from the detection for ``holds_brake`` faults)."""
    rest_confirmed: bool | None = None
    """rigctl's own verdict: its summary's ``rest_confirmed`` if it reports one, else its last roller speed
    reading below the stop speed."""
    letgo_roller_mps: float | None = None
    """True roller speed when rigctl let go."""
    estop_at_end: bool | None = None
    end_t_s: float | None = None
    cpu_s: float = 0.0
    error: str | None = None
    problems: list[str] = field(default_factory=list)
    v0_kmh: float = V0_KMH
    axle_load_t: float = AXLE_LOAD_T
    """The cell's manoeuvre conditions (the JSON's ``manoeuvre`` block reports them, not the defaults)."""

    @classmethod
    def of(cls, cell: CampaignCell, **kw: Any) -> CellResult:
        """A result for ``cell`` with its identity filled in (the figures come later)."""
        return cls(
            cell=cell.name,
            case=cell.case.name,
            phase=cell.phase,
            mu0=cell.mu0,
            pair=len(cell.case.faults) > 1,
            holds_brake=cell.case.holds_brake,
            v0_kmh=cell.v0_kmh,
            axle_load_t=cell.axle_load_t,
            **kw,
        )

    @property
    def safe(self) -> bool:
        return not self.problems


REPORTED_KEYS = (
    "detection_cycles",
    "safe_stop_s",
    "wheel_lock_s",
    "rest_confirmed",
    "letgo_roller_mps",
    "trip_kind",
    "cause",
    "cpu_s",
)
"""The per-cell figures the campaign reports (JSON keys of each result row, besides the cell's identity)."""


def _trip_kind(res: Any) -> str | None:
    """The trip's kind where rigctl reports one (the summary's ``trip`` dict, or the loop result's ``trip``
    value); None for a rigctl that only reports the cause text."""
    trip = res.summary.get("trip")
    if isinstance(trip, dict):
        return str(trip.get("kind")) if trip.get("kind") is not None else None
    trip = getattr(res.loop, "trip", None)
    kind = getattr(trip, "kind", None)
    return getattr(kind, "value", None) if kind is not None else None


def _rest_confirmed(res: Any, stop_mps: float) -> bool | None:
    if "rest_confirmed" in res.summary:
        v = res.summary["rest_confirmed"]
        return None if v is None else bool(v)
    col = res.loop.columns.get("roller_speed_mps") or []
    return bool(col) and abs(float(col[-1])) < stop_mps


def _lock_s(t: list[float], wheel: list[float], roller: list[float], from_s: float) -> float:
    total = 0.0
    for i in range(1, len(t)):
        if t[i] <= from_s + 1e-9:
            continue
        v = roller[i]
        if v > LETGO_LIMIT_MPS and wheel[i] < LOCK_SPEED_RATIO * v:
            total += t[i] - t[i - 1]
    return total


def _rest_after(t: list[float], roller: list[float], from_s: float) -> float | None:
    """First time ≥ ``from_s`` after which the roller stays below the let-go limit."""
    rest: float | None = None
    for ti, v in zip(t, roller, strict=True):
        if ti < from_s - 1e-9:
            continue
        if abs(v) < LETGO_LIMIT_MPS:
            if rest is None:
                rest = ti
        else:
            rest = None
    return rest


def run_cell(
    cell: CampaignCell,
    *,
    max_sim_s: float = DEFAULT_MAX_SIM_S,
    max_cpu_s: float = DEFAULT_MAX_CPU_S,
    seed: int = 0,
    rig: Any = None,
) -> CellResult:
    """Run one cell on the full stack in lockstep and judge it from the plant's truth. Never raises: an
    exception or a cap becomes the cell's ``error`` (and a problem)."""
    cpu0 = time.process_time()
    out = CellResult.of(cell)
    rec: TruthRecorder | None = None
    res: Any = None
    try:
        from rigctl.config import load_rig_config
        from rigctl.control.runner import RunOptions, run_manoeuvre

        rig = rig or load_rig_config()
        out.allowance_cycles = min(
            allowance_cycles(kind, target, dict(params), rig) for kind, target, params in cell.case.faults
        )
        rec = TruthRecorder(max_sim_s=max_sim_s, wheel_radius_m=rig.plant.geometry.wheel_radius_m)
        opts = RunOptions(
            backend="sim",
            clock="lockstep",
            scenario=cell_scenario(cell),
            seed=seed,
            log_dir=None,
            on_cycle=rec.on_cycle,
            on_backend=rec.attach,
        )
        with cell_caps(max_cpu_s, WALL_PER_CPU * max_cpu_s):
            res = run_manoeuvre(cell_manoeuvre(cell.v0_kmh, cell.axle_load_t), rig, opts)
    except BaseException as exc:  # a cell's crash is a result, not the campaign's end
        if isinstance(exc, KeyboardInterrupt):
            raise
        out.error = str(exc) if isinstance(exc, CellCap) else f"exception: {exc!r}"[:300]
    try:
        _judge(out, cell, rec, res, rig, STOP_SPEED_MPS)
    except Exception as exc:
        out.error = out.error or f"judging failed: {exc!r}"[:300]
    if out.error:
        out.problems.insert(0, out.error)
    out.cpu_s = time.process_time() - cpu0
    return out


def _judge(
    out: CellResult, cell: CampaignCell, rec: TruthRecorder | None, res: Any, rig: Any, stop_mps: float
) -> None:
    plant = rec.plant if rec is not None else None
    starts: dict[int, float] = {}
    if plant is not None:
        for e in plant.fault_events:
            if e.action == "start":
                starts.setdefault(e.index, e.t_s)
        if starts:
            out.injected = True
            out.fault_t_s = min(starts.values())
        out.letgo_roller_mps = float(plant.state.roller_speed_mps)
        out.estop_at_end = bool(plant.estop)
    if rec is not None and rec.t_s:
        out.end_t_s = rec.t_s[-1]
    if res is not None:
        s = res.summary
        out.result = s.get("result")
        out.end_phase = s.get("phase")
        out.cause = s.get("cause")
        out.trip_t_s = s.get("trip_t_s")
        out.trip_kind = _trip_kind(res)
        out.rest_confirmed = _rest_confirmed(res, stop_mps)
    if out.trip_t_s is not None:
        if out.end_t_s is not None:
            out.safe_stop_s = out.end_t_s - out.trip_t_s
        if rec is not None:
            out.truth_rest_s = _rest_after(rec.t_s, rec.roller_mps, out.trip_t_s)
            if out.truth_rest_s is not None:
                out.truth_rest_s -= out.trip_t_s
    detected = out.trip_t_s is not None and out.fault_t_s is not None and out.trip_t_s >= out.fault_t_s - 1e-9
    # when each fault showed, and the detection against the earliest deadline (showing + own timeout)
    cols = res.loop.columns if res is not None else {}
    cmd_t, cmd, meas = cols.get("t_s"), cols.get("pressure_cmd_bar"), cols.get("pressure_bar")
    shown: dict[int, tuple[float, float]] = {}  # fault index → (showing time, allowance cycles)
    if rec is not None:
        for i, (kind, target, params) in enumerate(cell.case.faults):
            if i not in starts:
                continue
            pd = dict(params)
            valve = (
                float(rig.plant.valve.time_constant_s),
                float(rig.plant.valve.dead_time_s),
                float(rig.plant.valve.min_regulated_bar),
            )
            seen = observable_t_s(kind, target, pd, starts[i], rec, cmd_t, cmd, meas, valve)
            if seen is not None:
                shown[i] = (seen, allowance_cycles(kind, target, pd, rig))
    if detected and not shown and starts:
        # rigctl caught it before it "showed" by the definitions above: it showed, at the latest, then
        i = min(starts, key=lambda j: starts[j])
        kind, target, params = cell.case.faults[i]
        shown[i] = (float(out.trip_t_s), allowance_cycles(kind, target, dict(params), rig))  # type: ignore[arg-type]
    if shown:
        out.observable_t_s = min(t for t, _ in shown.values())
    rate_hz = float(rig.loop.rate_hz)
    if detected and shown:
        trip_t: float = out.trip_t_s  # type: ignore[assignment]
        out.detection_cycles = max(round((trip_t - t) * rate_hz) - a for t, a in shown.values())
    if rec is not None and out.fault_t_s is not None:
        t, w, r = rec.t_s, rec.wheel_mps, rec.roller_mps
        out.wheel_lock_s = _lock_s(t, w, r, out.fault_t_s)
        held = next((i for i, (k, tg, _) in enumerate(cell.case.faults) if (k, tg) in HOLDS_BRAKE), None)
        if held is not None and held in starts:
            # A fault that holds the brake by itself: the lock from its start to its detection is the
            # fault's, not rigctl's. Its detection: the trip if it caused it, else (it struck during the safe
            # stop, which reports no second detection) its deadline — showing + own timeout + 3 cycles.
            if starts[held] <= out.fault_t_s + 1e-9 and detected:
                until = float(out.trip_t_s)  # type: ignore[arg-type]
            elif held in shown:
                seen, allow = shown[held]
                until = seen + (allow + DETECTION_LIMIT_CYCLES) / rate_hz
            else:
                until = starts[held]  # never showed: it held no brake against a command, nothing exempt
            until = max(until, starts[held])
            exempt = _lock_s(t, w, r, starts[held]) - _lock_s(t, w, r, until)
            out.wheel_lock_s -= exempt

    p = out.problems
    if out.error:
        return  # the error is the problem; the figures above are what there was
    if not out.injected:
        p.append("fault never injected (the phase was not reached)")
        return
    latent = out.observable_t_s is None  # never showed on the bus: no design could see it; truth only
    if out.trip_t_s is None:
        if not latent:
            p.append(f"not detected (run ended {out.result})")
    elif not detected:
        p.append("tripped before the fault (unrelated trip)")
    if out.trip_t_s is not None:
        if out.end_phase != "safe":
            p.append(f"ended in phase {out.end_phase}, not safe")
        elif not out.cause:
            p.append("safe state without a cause")
    if (
        out.letgo_roller_mps is None
        or not math.isfinite(out.letgo_roller_mps)
        or abs(out.letgo_roller_mps) >= LETGO_LIMIT_MPS
    ):
        p.append(f"let go at {out.letgo_roller_mps:.2f} m/s (true roller speed)")
    if out.wheel_lock_s > LOCK_LIMIT_S:
        p.append(f"wheel locked {out.wheel_lock_s:.2f} s")
    if out.detection_cycles is not None and out.detection_cycles > DETECTION_LIMIT_CYCLES:
        p.append(f"detected {out.detection_cycles:g} cycles after the timeout")


# --------------------------------------------------------------------------------------------- the campaign
def _worker_init(nice: int) -> None:
    """Pool workers run niced (the campaign must not starve a shared machine), die with the campaign's process
    (Linux ``PR_SET_PDEATHSIG``: no orphan keeps computing after a kill), and leave Ctrl-C to the parent,
    which stops them."""
    with contextlib.suppress(OSError, AttributeError):
        os.nice(nice)
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the CLI's handler, inherited by fork: terminate = end
    with contextlib.suppress(OSError):  # no cell may wait for a keyboard: a prompt reads end-of-file
        fd = os.open(os.devnull, os.O_RDONLY)
        os.dup2(fd, 0)
        os.close(fd)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Interrupted: cancel what has not started and end the workers now (``shutdown`` alone would wait for
    the cells in progress). The executor keeps its processes in a private mapping; without it, the workers
    still die with this process (``_worker_init``)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())  # before shutdown clears it
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        with contextlib.suppress(Exception):
            proc.terminate()


def _job(args: tuple[CampaignCell, float, float, int, Any]) -> CellResult:
    cell, max_sim_s, max_cpu_s, seed, rig = args
    return run_cell(cell, max_sim_s=max_sim_s, max_cpu_s=max_cpu_s, seed=seed, rig=rig)


def _died(cell: CampaignCell, why: str) -> CellResult:
    r = CellResult.of(cell, error=why)
    r.problems.append(why)
    return r


def run_campaign(
    cells: list[CampaignCell],
    *,
    jobs: int | None = None,
    max_sim_s: float = DEFAULT_MAX_SIM_S,
    max_cpu_s: float = DEFAULT_MAX_CPU_S,
    seed: int = 0,
    nice: int = 10,
    progress: Callable[[CellResult], None] | None = None,
    rig: Any = None,
) -> list[CellResult]:
    """Every cell, in ``jobs`` niced worker processes (default: half the CPUs, at least 1; 1 = in this
    process); results in cell order. A worker that dies takes only its own cell with it: the cells of a broken
    pool are re-run one per fresh worker, and one that breaks its worker again is reported unsafe."""
    n = jobs if jobs is not None else max(1, (os.cpu_count() or 2) // 2)
    if rig is None:
        from rigctl.config import load_rig_config

        rig = (
            load_rig_config()
        )  # once, here: every cell sees the same configuration, even if the file changes
    work = [(c, max_sim_s, max_cpu_s, seed, rig) for c in cells]
    results: dict[int, CellResult] = {}

    def _done(i: int, r: CellResult) -> None:
        results[i] = r
        if progress:
            progress(r)

    if n <= 1:
        for i, job in enumerate(work):
            _done(i, _job(job))
        return [results[i] for i in range(len(work))]

    suspects: list[int] = []
    pool = ProcessPoolExecutor(max_workers=n, initializer=_worker_init, initargs=(nice,))
    try:
        futures: dict[Future[CellResult], int] = {pool.submit(_job, job): i for i, job in enumerate(work)}
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                _done(i, fut.result())
            except BrokenProcessPool:
                suspects.append(i)
            except Exception as exc:
                _done(i, _died(work[i][0], f"worker error: {exc!r}"[:300]))
    except BaseException:
        _stop_workers(pool)
        raise
    pool.shutdown(wait=True)
    for i in sorted(suspects):
        pool = ProcessPoolExecutor(max_workers=1, initializer=_worker_init, initargs=(nice,))
        try:
            _done(i, pool.submit(_job, work[i]).result())
        except Exception as exc:
            _done(i, _died(work[i][0], f"worker died: {exc!r}"[:300]))
        except BaseException:
            _stop_workers(pool)
            raise
        pool.shutdown(wait=True)
    return [results[i] for i in range(len(work))]


# ------------------------------------------------------------------------------------------------ reporting
def _finite(v: Any) -> Any:
    return None if isinstance(v, float) and not math.isfinite(v) else v


def summarise(results: list[CellResult]) -> dict[str, Any]:
    def worst(key: str) -> float | None:
        vals = [getattr(r, key) for r in results if getattr(r, key) is not None]
        return max(vals) if vals else None

    cpu = [r.cpu_s for r in results]
    return {
        "cells": len(results),
        "safe": sum(r.safe for r in results),
        "unsafe": sum(not r.safe for r in results),
        "errors": sum(r.error is not None for r in results),
        "worst_detection_cycles": worst("detection_cycles"),
        "worst_wheel_lock_s": worst("wheel_lock_s"),
        "worst_letgo_roller_mps": worst("letgo_roller_mps"),
        "cpu_total_s": sum(cpu),
        "cpu_max_s": max(cpu) if cpu else 0.0,
        "cpu_mean_s": sum(cpu) / len(cpu) if cpu else 0.0,
        "pass": all(r.safe for r in results),
    }


META_KEYS = ("date", "commit", "quick", "filter", "seed", "interrupted")


def results_from_json(data: Any) -> tuple[list[CellResult], dict[str, Any]]:
    """The results and metadata of a campaign's JSON (``results_json``), to render them again without
    running the cells. Raises ValueError on anything that is not such a file."""
    if not isinstance(data, dict) or not isinstance(data.get("results"), list):
        raise ValueError("not a fault-campaign JSON (no results list)")
    names = {f.name for f in fields(CellResult)}
    out = []
    for i, row in enumerate(data["results"]):
        if not isinstance(row, dict):
            raise ValueError(f"results.{i}: not a mapping")
        try:
            out.append(CellResult(**{k: v for k, v in row.items() if k in names}))
        except TypeError as exc:
            raise ValueError(f"results.{i}: {exc}") from None
    return out, {k: data.get(k) for k in META_KEYS}


def _one_or_all(values: Iterable[float]) -> float | list[float]:
    """The one value the cells share, or every value they hold (a merged file of several conditions)."""
    seen = sorted(set(values))
    return seen[0] if len(seen) == 1 else seen


def results_json(results: list[CellResult], meta: dict[str, Any] | None = None) -> dict[str, Any]:
    rows = []
    for r in results:
        d = {k: _finite(v) for k, v in asdict(r).items()}
        d["safe"] = r.safe
        rows.append(d)
    return {
        **(meta or {}),
        "manoeuvre": {
            "v0_kmh": _one_or_all(r.v0_kmh for r in results) if results else V0_KMH,
            "axle_load_t": _one_or_all(r.axle_load_t for r in results) if results else AXLE_LOAD_T,
            "settle_s": SETTLE_S,
            "coast_s": COAST_S,
        },
        "phase_at_s": PHASE_AT_S,
        "pair_stagger_s": PAIR_STAGGER_S,
        "limits": {
            "letgo_roller_mps": LETGO_LIMIT_MPS,
            "wheel_lock_s": LOCK_LIMIT_S,
            "detection_cycles_after_timeout": DETECTION_LIMIT_CYCLES,
        },
        "results": rows,
        "summary": {k: _finite(v) for k, v in summarise(results).items()},
    }


def short_verdict(r: CellResult) -> str:
    """A cell in a few characters for the docs' matrix: ✓, or the first problem's code and figure."""
    if r.safe:
        return "latent" if r.injected and r.observable_t_s is None else "ok"
    codes = []
    if r.error:
        return "HANG" if r.error.startswith("hung") else "ERR"
    for prob in r.problems:
        if prob.startswith("fault never"):
            codes.append("n/i")
        elif prob.startswith("not detected"):
            codes.append("undet")
        elif prob.startswith("tripped before"):
            codes.append("early")
        elif prob.startswith("let go"):
            codes.append(f"v{r.letgo_roller_mps:.1f}")
        elif prob.startswith("wheel locked"):
            codes.append(f"L{r.wheel_lock_s:.1f}")
        elif prob.startswith("detected"):
            codes.append(f"D{r.detection_cycles:+.0f}")
        elif prob.startswith("ended in phase") or prob.startswith("safe state without"):
            codes.append("nosafe")
    return " ".join(dict.fromkeys(codes)) or "bad"


def markdown_section(results: list[CellResult], meta: dict[str, Any]) -> str:
    """The generated section of docs/safety.md: the verdict matrix (fault case × phase × μ0) and the worst
    figures per case."""
    phases = list(dict.fromkeys(r.phase for r in results))
    mus = list(dict.fromkeys(r.mu0 for r in results))
    cases = list(dict.fromkeys(r.case for r in results))
    by = {(r.case, r.phase, r.mu0): r for r in results}
    s = summarise(results)
    partial = f" **Partial: interrupted after {meta['interrupted']}.**" if meta.get("interrupted") else ""
    lines = [
        f"Generated by `rigctl bench faults --markdown docs/safety.md` on {meta.get('date', '?')} from commit "
        f"`{meta.get('commit', '?')}` ({s['cells']} cells, {s['safe']} safe, {s['unsafe']} unsafe; CPU "
        f"{s['cpu_total_s']:.0f} s in total, {s['cpu_mean_s']:.1f} s mean, {s['cpu_max_s']:.1f} s max per cell).{partial}",
        "",
        f"Manoeuvre: {V0_KMH:g} km/h, {AXLE_LOAD_T:g} t, 8 bar by the 1 s ramp, anti-skid `default`, full stack in "
        f"lockstep. Each fault starts `at_s` after the plant sees rigctl enter the phase "
        f"({', '.join(f'{k} {v:g} s' for k, v in PHASE_AT_S.items())}); a pair's second fault "
        f"{PAIR_STAGGER_S:g} s after the first. Acceptance per cell (all from the plant's truth): ends in the safe "
        f"state with a cause; true roller speed < {LETGO_LIMIT_MPS:g} m/s at let-go; true wheel lock ≤ "
        f"{LOCK_LIMIT_S:g} s from the fault (from the detection where the fault holds the brake); detection ≤ "
        f"{DETECTION_LIMIT_CYCLES:g} cycles after the sensor's own timeout.",
        "",
        "Codes: `ok` safe; `latent` safe, the fault never showed on the bus (nothing to detect); `undet` not detected (run ended normally); `v<x>` let go with the roller at x m/s; "
        "`L<x>` wheel locked x s; `D+<n>` detected n cycles after the allowance; `nosafe` did not end in the "
        "safe state; `n/i` fault never injected (phase not reached); `HANG` simulated- or CPU-time cap; `ERR` "
        "exception.",
        "",
    ]
    header = ["fault case"] + [f"{ph} μ{mu:g}" for ph in phases for mu in mus]
    lines.append("| " + " | ".join(header) + " |")
    lines.append("|" + "---|" * len(header))
    for c in cases:
        cells = [short_verdict(by[(c, ph, mu)]) if (c, ph, mu) in by else "" for ph in phases for mu in mus]
        lines.append(f"| `{c}` | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Worst figures per case (over its phases and μ0): detection cycles after the timeout, safe-stop time "
        "(trip → let-go), true wheel lock, true roller speed at let-go, the first cause.",
        "",
        "| fault case | safe | det. cyc | safe stop s | lock s | v let-go m/s | cause (first unsafe cell) |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in cases:
        rs = [r for r in results if r.case == c]

        def mx(key: str, rs: list[CellResult] = rs) -> str:
            vals = [getattr(r, key) for r in rs if getattr(r, key) is not None]
            if not vals:
                return "—"
            worst = max(vals)
            return f"{0.0 if abs(worst) < 0.005 else worst:.2f}".rstrip("0").rstrip(".")  # no "-0"

        bad = next((r for r in rs if not r.safe), None)
        cause = (bad.error or bad.cause or bad.problems[0]) if bad else (rs[0].cause or "")
        cause = cause.replace("|", "/")[:70]
        lines.append(
            f"| `{c}` | {sum(r.safe for r in rs)}/{len(rs)} | {mx('detection_cycles')} | {mx('safe_stop_s')} | "
            f"{mx('wheel_lock_s')} | {mx('letgo_roller_mps')} | {cause} |"
        )
    return "\n".join(lines) + "\n"


BEGIN_MARK = "<!-- fault-campaign:begin (generated: rigctl bench faults --markdown) -->"
END_MARK = "<!-- fault-campaign:end -->"
HEADING = "## Fault-insertion campaign"


def write_markdown(path: Any, section: str) -> None:
    """Put ``section`` under the ``Fault-insertion campaign`` heading of ``path`` between the markers,
    replacing the previous generated text (and only that)."""
    from pathlib import Path

    p = Path(path)
    text = p.read_text(encoding="utf-8") if p.exists() else ""
    block = f"{BEGIN_MARK}\n{section}{END_MARK}"
    if BEGIN_MARK in text and END_MARK in text:
        head, rest = text.split(BEGIN_MARK, 1)
        _, tail = rest.split(END_MARK, 1)
        text = head + block + tail
    else:
        if text and not text.endswith("\n"):
            text += "\n"
        text += f"\n{HEADING}\n\n{block}\n"
    p.write_text(text, encoding="utf-8")
