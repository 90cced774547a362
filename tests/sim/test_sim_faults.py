"""Each fault kind of the shipped scenarios shows up on the bus as docs/sim.md specifies, and the nodes go to
their fail-safe when RIGCTL's heartbeat is lost."""

from __future__ import annotations

import itertools
import math
import statistics

import pytest
from sim_helpers import DB, Frame, Run, start

from rigctl.sim.nodes.base import ERR_REBOOTED, STATE_BOOT
from rigctl.sim.scenario import load_scenario

BRAKE_AT_S = 0.1
NODE_OF = {
    "wheel_encoder": "WHEEL_ENC",
    "roller_encoder": "ROLLER_ENC",
    "force_beam": "FORCE_BEAM",
    "valve": "VALVE",
    "drive": "DRIVE",
}


def step_to(p_bar: float, t0_s: float = BRAKE_AT_S):  # type: ignore[no-untyped-def]
    return lambda t: p_bar if t >= t0_s else 0.0


def run_scenario(name: str, until_s: float, **kw: object) -> Run:
    kw.setdefault("pressure_bar", step_to(3.0))
    run = start(load_scenario(name), **kw)  # type: ignore[arg-type]
    try:
        run.run_until(until_s)
    finally:
        run.close()
    assert run.plant.brake_t_s == pytest.approx(BRAKE_AT_S)
    return run


def window(frames: list[Frame], t0: float, t1: float) -> list[Frame]:
    return [f for f in frames if t0 - 1e-9 <= f.t_s < t1 - 1e-9]


def node_ids(node: str) -> set[int]:
    return {m.frame_id for m in DB.messages if node in m.senders}


@pytest.mark.parametrize("target", list(NODE_OF))
def test_sensor_dropout_silences_the_node(target: str) -> None:
    short = {"wheel_encoder": "wheel", "roller_encoder": "roller", "force_beam": "force"}.get(target, target)
    run = run_scenario(f"fault-sensor-dropout-{short}", BRAKE_AT_S + 2.5)
    t0 = BRAKE_AT_S + 2.0
    ids = node_ids(NODE_OF[target])
    during = [f for f in window(run.stub.frames, t0, t0 + 0.2) if f.frame_id in ids]
    before = {f.frame_id for f in window(run.stub.frames, t0 - 0.2, t0)}
    after = {f.frame_id for f in window(run.stub.frames, t0 + 0.2, t0 + 0.4)}
    assert during == []
    assert ids <= before and ids <= after  # heartbeat (100 ms) included on both sides
    # Every other node kept sending.
    others = {f.frame_id for f in window(run.stub.frames, t0, t0 + 0.2)}
    assert others and not (others & ids)


def test_frozen_value_keeps_counter_rolling_with_a_stuck_count() -> None:
    run = run_scenario("fault-frozen-value-wheel", BRAKE_AT_S + 2.2)
    t0 = BRAKE_AT_S + 1.5
    frozen = [f.decode() for f in window(run.stub.of("WHEEL_ENC"), t0, t0 + 0.5)]
    assert len(frozen) == 500
    assert len({d["Count"] for d in frozen}) == 1
    stamps = [d["TimestampUs"] for d in frozen]
    assert all((b - a) % (1 << 24) == 1000 for a, b in itertools.pairwise(stamps))
    counters = [d["Counter"] for d in frozen]
    assert all((b - a) % 16 == 1 for a, b in itertools.pairwise(counters))
    after = [f.decode()["Count"] for f in window(run.stub.of("WHEEL_ENC"), t0 + 0.5, t0 + 0.6)]
    assert len(set(after)) > 50  # moving again
    roller = [f.decode()["Count"] for f in window(run.stub.of("ROLLER_ENC"), t0, t0 + 0.5)]
    assert len(set(roller)) == len(roller)  # the roller was turning all along


def test_frozen_force_beam_repeats_its_last_reading() -> None:
    run = run_scenario("fault-frozen-value-force", BRAKE_AT_S + 2.1)
    t0 = BRAKE_AT_S + 1.5
    raw = [f.decode()["RawCounts"] for f in window(run.stub.of("FORCE_BEAM"), t0, t0 + 0.5)]
    assert len(raw) == 500 and len(set(raw)) == 1
    before = [f.decode()["RawCounts"] for f in window(run.stub.of("FORCE_BEAM"), t0 - 0.1, t0)]
    assert len(set(before)) > 10  # live noise before


def test_noise_burst_on_the_force_beam() -> None:
    run = run_scenario("fault-noise-burst-force", BRAKE_AT_S + 1.5)
    t0 = BRAKE_AT_S + 1.0
    span = 0.001  # N per count, configs/calibration.yaml
    quiet = [f.decode()["RawCounts"] * span for f in window(run.stub.of("FORCE_BEAM"), t0 - 0.3, t0)]
    burst = [f.decode()["RawCounts"] * span for f in window(run.stub.of("FORCE_BEAM"), t0, t0 + 0.3)]
    assert statistics.stdev(quiet) < 10.0
    assert statistics.stdev(burst) == pytest.approx(200.0, rel=0.2)


def test_spike_is_one_frame_off_by_its_amplitude() -> None:
    run = run_scenario("fault-spike-wheel", BRAKE_AT_S + 1.1)
    counts = [
        (f.t_s, f.decode()["Count"])
        for f in window(run.stub.of("WHEEL_ENC"), BRAKE_AT_S + 0.9, BRAKE_AT_S + 1.1)
    ]
    # Deviation of each count from the mean of its neighbours (smooth motion: a few counts at most).
    dev = [
        (counts[i][0], counts[i][1] - (counts[i - 1][1] + counts[i + 1][1]) / 2)
        for i in range(1, len(counts) - 1)
    ]
    spikes = [(t, d) for t, d in dev if abs(d) > 400]  # its neighbours see half of it
    assert len(spikes) == 1
    t, d = spikes[0]
    assert t == pytest.approx(BRAKE_AT_S + 1.0, abs=1.5e-3)
    assert d == pytest.approx(500, abs=10)


def test_counter_reset_is_a_node_reboot() -> None:
    run = run_scenario("fault-counter-reset-roller", BRAKE_AT_S + 2.3)
    t0 = BRAKE_AT_S + 2.0
    enc = run.stub.of("ROLLER_ENC")
    assert window(enc, t0 + 0.001, t0 + 0.05) == []
    first = window(enc, t0 + 0.05, t0 + 0.06)[0].decode()
    assert first["Counter"] == 0
    assert first["Count"] < 10 or first["Count"] > (1 << 32) - 10  # restarted at 0 (noise may read -1)
    hb = window(run.stub.of("HB_ROLLER_ENC"), t0 + 0.05, t0 + 0.3)[0].decode()
    assert hb["Counter"] == 0 and hb["UptimeS"] == 0
    assert hb["State"] == STATE_BOOT and int(hb["Errors"]) & ERR_REBOOTED


def test_stuck_valve_ignores_the_command_and_reports_tracking_fault() -> None:
    # 3 bar from 0.1 s, then 6 bar from 1.0 s; the valve sticks at 0.6 s (0.5 s after brake application).
    run = run_scenario(
        "fault-stuck-valve", 2.0, pressure_bar=lambda t: 0.0 if t < BRAKE_AT_S else (3.0 if t < 1.0 else 6.0)
    )
    status = [f.decode() for f in window(run.stub.of("VALVE_STATUS"), 1.0, 2.0)]
    assert max(abs(s["Pressure"] - 3.0) for s in status) < 0.1
    faulted = [f.t_s for f in window(run.stub.of("VALVE_STATUS"), 1.0, 2.0) if f.decode()["FaultTracking"]]
    timeout = run.plant.rig.sim.valve.tracking_timeout_s
    # the board judges against where the healthy valve would be (lag and dead time lumped: 65 ms), which is
    # more than tracking_error_bar (1 bar) above the stuck 3 bar once it has covered a third of the 3 bar step
    tau_s = run.plant.rig.plant.valve.time_constant_s + run.plant.rig.plant.valve.dead_time_s
    off_s = tau_s * math.log(3.0 / (3.0 - run.plant.rig.sim.valve.tracking_error_bar))
    assert faulted and faulted[0] == pytest.approx(1.0 + off_s + timeout, abs=0.005)  # after the 6 bar demand
    healthy = run_scenario(
        "dry", 2.0, pressure_bar=lambda t: 0.0 if t < BRAKE_AT_S else (3.0 if t < 1.0 else 6.0)
    )
    late = [f.decode() for f in window(healthy.stub.of("VALVE_STATUS"), 1.5, 2.0)]
    assert min(s["Pressure"] for s in late) > 5.8 and not any(s["FaultTracking"] for s in late)


def _rise_time_s(run: Run, level_bar: float) -> float:
    return (
        next(f.t_s for f in run.stub.of("VALVE_STATUS") if f.decode()["Pressure"] >= level_bar) - BRAKE_AT_S
    )


def test_slow_valve_is_ten_times_slower() -> None:
    slow = run_scenario("fault-slow-valve", 2.0)
    healthy = run_scenario("dry", 2.0)
    level = 3.0 * (1 - 0.368)  # one time constant after the dead time
    t_slow, t_healthy = _rise_time_s(slow, level), _rise_time_s(healthy, level)
    assert t_healthy == pytest.approx(0.015 + 0.05, abs=0.005)
    assert t_slow == pytest.approx(10 * t_healthy, rel=0.1)


def test_unknown_id_flood() -> None:
    run = run_scenario("fault-unknown-id-flood", BRAKE_AT_S + 1.7)
    known = {m.frame_id for m in DB.messages}
    unknown = [f for f in run.stub.frames if f.frame_id not in known]
    t0 = BRAKE_AT_S + 1.0
    assert len(unknown) == pytest.approx(2000 * 0.5, abs=2)
    assert all(t0 - 1e-9 <= f.t_s < t0 + 0.5 + 1e-9 for f in unknown)


def test_estop_latches_and_the_chain_cuts_drive_and_vents_valve() -> None:
    run = run_scenario("fault-estop", 2.2, drive=lambda t: (True, 12.42, False))
    t0 = BRAKE_AT_S + 1.5
    estop = [(f.t_s, f.decode()) for f in run.stub.of("SAFETY_ESTOP")]
    first = next((t, d) for t, d in estop if d["EstopActive"])
    assert first[0] == pytest.approx(t0, abs=1.5e-3)  # sent on change, not at the next 10 ms cycle
    assert first[1]["SrcButton"] == 1 and first[1]["SrcWatchdog"] == 0
    assert all(d["EstopActive"] for t, d in estop if t >= first[0])  # latched
    # a stop of category 1 (docs/safety.md): the drive decelerates the flywheel whatever rigctl asks (here
    # it still asks for 12.42 m/s), never drives it, and removes torque once it stands
    drive = [f.decode() for f in window(run.stub.of("DRIVE_STATUS"), t0 + 0.02, 2.2)]
    assert drive and all(d["Torque"] <= 1e-6 for d in drive)
    speeds = [d["Speed"] for d in drive]
    assert speeds[-1] < speeds[0] - 0.5
    valve = [f.decode() for f in window(run.stub.of("VALVE_STATUS"), t0 + 0.01, 2.2)]
    assert all(v["Vented"] for v in valve)
    assert valve[-1]["Pressure"] < 0.1
    before = [f.decode() for f in window(run.stub.of("DRIVE_STATUS"), t0 - 0.2, t0)]
    assert all(d["Enabled"] for d in before)


def test_lost_rigctl_heartbeat_sends_every_node_to_its_failsafe() -> None:
    run = start(
        load_scenario("dry"),
        pressure_bar=step_to(3.0),
        drive=lambda t: (True, 12.42, False),
        heartbeat=lambda t: t < 0.5,
    )
    try:
        run.run_until(1.0)
    finally:
        run.close()
    # The last heartbeat is at 0.49 s.
    lost_at = 0.49 + run.plant.rig.sim.timing.heartbeat_timeout_s + 0.002
    ok = [f.decode() for f in window(run.stub.of("VALVE_STATUS"), 0.3, 0.5)]
    assert not any(v["CmdTimeout"] or v["Vented"] for v in ok)
    lost = [f.decode() for f in window(run.stub.of("VALVE_STATUS"), lost_at, 1.0)]
    assert lost and all(v["CmdTimeout"] and v["Vented"] for v in lost)
    drive = [f.decode() for f in window(run.stub.of("DRIVE_STATUS"), lost_at + 0.01, 1.0)]
    # the chain latches (SrcWatchdog) and the drive stops the flywheel (category 1), never driving it
    assert drive and all(d["CmdTimeout"] and d["Torque"] <= 1e-6 for d in drive)
    estop = [f.decode() for f in window(run.stub.of("SAFETY_ESTOP"), lost_at, 1.0)]
    assert estop and all(e["EstopActive"] and e["SrcWatchdog"] for e in estop)
    hb = [f.decode() for f in window(run.stub.of("HB_VALVE"), lost_at, 1.0)]
    assert hb and all(int(h["Errors"]) & 0x02 for h in hb)


def test_safety_node_dropout_and_reboot_are_allowed_but_not_noise() -> None:
    from rigctl.base.errors import ConfigError
    from rigctl.base.yamlio import validate_data
    from rigctl.sim.scenario import Scenario

    sc = validate_data(
        Scenario,
        {"faults": [{"at_s": 0.1, "kind": "sensor_dropout", "target": "safety", "time_base": "run"}]},
    )
    run = start(sc)
    try:
        run.run_until(0.5)
    finally:
        run.close()
    assert window(run.stub.frames, 0.1, 0.5) and not [
        f for f in window(run.stub.frames, 0.101, 0.5) if f.frame_id in node_ids("SAFETY")
    ]
    with pytest.raises(ConfigError, match="needs target"):
        validate_data(Scenario, {"faults": [{"at_s": 0, "kind": "spike", "target": "safety"}]})


def _reboot(target: str, at_s: float = 0.3, boot_s: float = 0.05) -> Run:
    from rigctl.base.yamlio import validate_data
    from rigctl.sim.scenario import Scenario

    sc = validate_data(
        Scenario,
        {
            "faults": [
                {
                    "at_s": at_s,
                    "kind": "counter_reset",
                    "target": target,
                    "duration_s": boot_s,
                    "time_base": "run",
                }
            ]
        },
    )
    run = start(sc, keep_truth=True, pressure_bar=step_to(3.0), drive=lambda t: (True, 12.42, False))
    try:
        run.run_until(0.6)
    finally:
        run.close()
    return run


def test_rebooting_valve_vents_while_it_boots_then_follows_commands_again() -> None:
    run = _reboot("valve")
    p = {round(tr.t_s, 6): tr.caliper_pressure_bar for tr in run.truths}
    assert p[0.3] > 2.9
    assert p[0.35] < 0.55 * p[0.3]  # venting during the 50 ms boot (15 ms dead time, then lag 0.05 s)
    assert p[0.6] == pytest.approx(3.0, abs=0.05)  # regulating again after the next command
    first = window(run.stub.of("VALVE_STATUS"), 0.35, 0.4)[0].decode()
    assert first["Counter"] == 0


def test_rebooting_drive_removes_torque_and_rebooting_safety_latches() -> None:
    run = _reboot("drive")
    assert all(
        ex["drive_torque_nm"] == 0.0
        for tr, ex in zip(run.truths, run.extras, strict=True)
        if 0.302 < tr.t_s < 0.35
    )
    assert any(ex["drive_enabled"] for tr, ex in zip(run.truths, run.extras, strict=True) if tr.t_s > 0.4)
    safety = _reboot("safety")
    after = [f.decode() for f in window(safety.stub.of("SAFETY_ESTOP"), 0.35, 0.6)]
    assert after and all(e["EstopActive"] and e["SrcWatchdog"] for e in after)  # comes up in the safe state
