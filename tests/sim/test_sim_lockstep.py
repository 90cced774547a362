"""Lockstep: byte-identical frame streams for the same inputs and seed; open-loop braking as the offline model;
every message on its DBC cycle time; ground truth beside, never on, the bus."""

from __future__ import annotations

import itertools
import math

import pytest
from sim_helpers import DB, start

from rigctl.can.dbc import counts_per_rev, load_dbc
from rigctl.config import load_rig_config
from rigctl.model.friction import make_law
from rigctl.model.offline import simulate_brake
from rigctl.sim.plant import TRUTH_ROW_FIELDS
from rigctl.sim.scenario import Scenario, load_scenario

BRAKE_AT_S = 0.1


def ramp_to(p_bar: float, t0_s: float, ramp_s: float = 1.0):  # type: ignore[no-untyped-def]
    def law(t: float) -> float:
        if t < t0_s:
            return 0.0
        return p_bar * min(1.0, (t - t0_s) / ramp_s)

    return law


def _noisy_run(seed: int) -> str:
    sc = Scenario.model_validate(
        {
            "mu0": 0.4,
            "faults": [
                {"at_s": 0.2, "kind": "noise_burst", "target": "force_beam", "duration_s": 0.1},
                {"at_s": 0.3, "kind": "unknown_id_flood", "duration_s": 0.05},
            ],
        }
    )
    run = start(sc, seed=seed, pressure_bar=ramp_to(6.0, BRAKE_AT_S, 0.3))
    try:
        run.run_until(0.6)
        return run.stub.digest()
    finally:
        run.close()


def test_same_inputs_and_seed_give_byte_identical_frames() -> None:
    a, b = _noisy_run(7), _noisy_run(7)
    assert a == b
    assert _noisy_run(8) != a  # the seed matters (noise), so the hash is not trivially constant


def test_every_message_at_its_dbc_cycle_time() -> None:
    run = start(load_scenario())
    try:
        run.run_until(1.0)
    finally:
        run.close()
    db = load_dbc()
    for msg in db.messages:
        if "RIGCTL" in msg.senders or "WSP_ECU" in msg.senders:  # rigctl's, or the external ECU's
            continue
        frames = run.stub.of(msg.name)
        expected = round(1.0 / (msg.cycle_time / 1000.0))
        assert len(frames) == expected, msg.name
        gaps = {round(b.t_s - a.t_s, 9) for a, b in itertools.pairwise(frames)}
        assert gaps == {msg.cycle_time / 1000.0}, msg.name
        counters = [f.decode()["Counter"] for f in frames]
        assert all((b - a) % 16 == 1 for a, b in itertools.pairwise(counters)), msg.name
    # Nothing but DBC frames of the plant's nodes, and no truth on the bus.
    plant_ids = {m.frame_id for m in db.messages if not {"RIGCTL", "WSP_ECU"} & set(m.senders)}
    assert {f.frame_id for f in run.stub.frames} == plant_ids


@pytest.mark.parametrize(
    ("v0", "mass", "p_bar"),
    [(12.42, 96.0, 3.0), (6.21, 128.0, 4.0), (18.63, 180.0, 5.0)],
    ids=["100kmh-12t-3bar", "50kmh-16t-4bar", "150kmh-22.5t-5bar"],
)
def test_open_loop_braking_matches_the_offline_model(v0: float, mass: float, p_bar: float) -> None:
    """A fixed pressure by the paper's 1 s ramp: stop time and distance within 1 % of the offline stiff
    solver, from the truth and from the roller encoder's counts on the bus (measured: ≤ 0.06 %)."""
    rig = load_rig_config()
    ref = simulate_brake(rig.plant, mass, make_law("fingberg", 0.4), v0, pressure_bar=p_bar)
    assert not ref.slid
    run = start(
        load_scenario("dry"),
        rig=rig,
        mass_kg=mass,
        initial_speed_mps=v0,
        keep_truth=True,
        pressure_bar=ramp_to(p_bar, BRAKE_AT_S),
    )
    stop_speed = rig.plant.counting.stop_speed_mps
    try:
        run.run_until(
            BRAKE_AT_S + ref.t_stop_from_ramp_s * 1.05,
            stop=lambda r: len(r.truths) > 10 and r.truths[-10].roller_speed_mps < stop_speed,  # 10 ms on
        )
    finally:
        run.close()
    stopped = next(tr for tr in run.truths if tr.roller_speed_mps < stop_speed)
    t_stop = stopped.t_s - BRAKE_AT_S
    at_brake = next(tr for tr in run.truths if tr.t_s >= BRAKE_AT_S - 1e-9)
    s_stop = (stopped.roller_angle_rad - at_brake.roller_angle_rad) * rig.plant.geometry.roller_radius_m
    assert t_stop == pytest.approx(ref.t_stop_from_ramp_s, rel=0.01)
    assert s_stop == pytest.approx(ref.s_stop_from_ramp_m, rel=0.01)

    # The same distance from what rigctl sees: roller encoder counts (the DBC's resolution) in between.
    enc = run.stub.of("ROLLER_ENC")
    c0 = next(f for f in enc if f.t_s >= BRAKE_AT_S - 1e-9).decode()["Count"]
    c1 = next(f for f in enc if f.t_s >= stopped.t_s - 1e-9).decode()["Count"]
    cpr = counts_per_rev(DB, "ROLLER_ENC")
    s_bus = ((c1 - c0) % (1 << 32)) / cpr * 2 * math.pi * rig.plant.geometry.roller_radius_m
    assert s_bus == pytest.approx(ref.s_stop_from_ramp_m, rel=0.01)
    # The wheel did not slide (as offline), and the truth says so.
    assert max(tr.creepage for tr in run.truths) < rig.plant.counting.slide_creepage


def test_truth_sink_gets_every_frame_with_scenario_extras() -> None:
    run = start(
        load_scenario("low-adhesion-patch"), keep_truth=True, pressure_bar=ramp_to(2.0, BRAKE_AT_S, 0.05)
    )
    try:
        run.run_until(0.5)
    finally:
        run.close()
    assert len(run.truths) == 500
    last = run.extras[-1]
    assert last["brake_applied"] and last["mu0"] == 0.4
    assert last["distance_since_brake_m"] > 0.0
    assert run.truths[-1].adhesion_limit_n > 0.0


def test_truth_row_sink_carries_the_truth_sinks_record() -> None:
    """The run log's lean row (``truth_row_sink``) is the record the dict sink's truth and extras make: the
    truth's fields the extras do not have, then the extras' numeric values (``t_s``, ``mu0`` from them)."""
    rows: list[tuple[float, tuple[object, ...]]] = []
    run = start(
        load_scenario("low-adhesion-patch"), keep_truth=True, pressure_bar=ramp_to(2.0, BRAKE_AT_S, 0.05)
    )
    run.plant.truth_row_sink = lambda t_s, row: rows.append((t_s, row))
    try:
        run.run_until(0.6)
    finally:
        run.close()
    assert len(rows) == len(run.truths) == 600
    for (t_s, row), truth, extras in zip(rows, run.truths, run.extras, strict=True):
        numeric = {k: v for k, v in extras.items() if v is None or isinstance(v, int | float | bool)}
        rec = {k: v for k, v in vars(truth).items() if k not in numeric} | numeric
        assert tuple(rec) == TRUTH_ROW_FIELDS
        assert row == tuple(rec.values())
        assert t_s == truth.t_s
    assert any(r[1][TRUTH_ROW_FIELDS.index("brake_applied")] for r in rows)


def test_adhesion_patch_changes_mu0_along_the_distance() -> None:
    sc = Scenario.model_validate({"mu0": 0.4, "adhesion": [{"from_m": 1.0, "to_m": 2.0, "mu0": 0.07}]})
    run = start(sc, keep_truth=True, pressure_bar=ramp_to(2.0, BRAKE_AT_S, 0.05))
    try:
        run.run_until(0.5)
    finally:
        run.close()
    for tr, ex in zip(run.truths, run.extras, strict=True):
        d = ex["distance_since_brake_m"]
        if d is not None and 1.05 < d < 1.95:
            assert tr.mu0 == 0.07
        elif d is None or d < 0.95 or d > 2.05:
            assert tr.mu0 == 0.4
    assert any(tr.mu0 == 0.07 for tr in run.truths)
    assert DB is not None
