"""Node behaviour beyond faults: drive spin-up and coast, valve range and fail-safe, encoder and force-beam
readings against the truth, heartbeats."""

from __future__ import annotations

import math

import pytest
from sim_helpers import DB, start

from rigctl.can.calibration import load_calibration
from rigctl.can.dbc import counts_per_rev, start_delay_s
from rigctl.config import load_rig_config
from rigctl.sim.scenario import load_scenario


def test_drive_spins_the_roller_up_within_its_torque_limit_then_coasts() -> None:
    rig = load_rig_config()
    target = 12.42
    run = start(
        load_scenario(),
        rig=rig,
        initial_speed_mps=0.0,
        keep_truth=True,
        drive=lambda t: (True, target, False) if t < 7.0 else (False, 0.0, True),
    )
    try:
        run.run_until(7.5)
    finally:
        run.close()
    status = [(f.t_s, f.decode()) for f in run.stub.of("DRIVE_STATUS")]
    limit = rig.sim.drive.torque_limit_nm
    assert max(abs(d["Torque"]) for _, d in status) <= limit + 0.01
    # The set-point ramp (3 m/s² by default) sets the spin-up time: ~4.1 s to 12.42 m/s.
    at_speed = next(t for t, d in status if d["AtSpeed"])
    assert at_speed == pytest.approx(target / rig.sim.drive.ramp_mps2, abs=0.5)
    settled = [d for t, d in status if 5.5 < t < 7.0]
    assert all(abs(d["Speed"] - target) < 0.05 and d["Enabled"] for d in settled)
    # The wheelset follows the roller through the contact (no slip to speak of while driving).
    tr = next(x for x in run.truths if x.t_s >= 6.0)
    assert tr.wheel_speed_mps == pytest.approx(tr.roller_speed_mps, rel=1e-3)
    # Torque off: no torque, the roller coasts (only contact losses: slowly).
    coast = [d for t, d in status if t > 7.02]
    assert coast and all(d["Torque"] == 0 and d["TorqueOffActive"] and not d["Enabled"] for d in coast)
    assert coast[-1]["Speed"] == pytest.approx(target, abs=0.1)


def test_drive_ignores_enable_without_rigctl_heartbeat() -> None:
    run = start(
        load_scenario(),
        initial_speed_mps=0.0,
        drive=lambda t: (True, 5.0, False),
        heartbeat=lambda t: False,
    )
    try:
        run.run_until(0.5)
    finally:
        run.close()
    status = [f.decode() for f in run.stub.of("DRIVE_STATUS")]
    assert all(d["CmdTimeout"] and not d["Enabled"] and d["Speed"] == 0 for d in status)


def test_valve_vents_below_one_bar_and_regulates_up_to_eight() -> None:
    run = start(load_scenario(), keep_truth=True, pressure_bar=lambda t: 0.8 if t < 0.5 else 8.0)
    try:
        run.run_until(1.0)
    finally:
        run.close()
    status = [(f.t_s, f.decode()) for f in run.stub.of("VALVE_STATUS")]
    assert all(d["Vented"] and d["Pressure"] < 0.1 for t, d in status if t < 0.5)
    assert all(not d["Vented"] for t, d in status if t > 0.51)
    assert status[-1][1]["Pressure"] == pytest.approx(8.0, abs=0.05)
    assert run.plant.brake_t_s == pytest.approx(0.5)  # 0.8 bar is a vent, not a brake application


def test_encoders_and_force_beam_read_the_truth() -> None:
    rig = load_rig_config()
    run = start(load_scenario(), rig=rig, keep_truth=True, pressure_bar=lambda t: 3.0)
    try:
        run.run_until(1.0)
    finally:
        run.close()
    truth = {round(t.t_s, 6): t for t in run.truths}
    for name, angle in (("WHEEL_ENC", "wheel_angle_rad"), ("ROLLER_ENC", "roller_angle_rad")):
        cpr = counts_per_rev(DB, name)
        frames = run.stub.of(name)
        first, last = frames[0], frames[-1]
        dc = (last.decode()["Count"] - first.decode()["Count"]) % (1 << 32)
        dt_us = (last.decode()["TimestampUs"] - first.decode()["TimestampUs"]) % (1 << 24)
        true_angle = getattr(truth[round(last.t_s, 6)], angle) - getattr(truth[round(first.t_s, 6)], angle)
        assert dc / cpr * 2 * math.pi == pytest.approx(true_angle, abs=3 * 2 * math.pi / cpr)
        assert dt_us == round((last.t_s - first.t_s) * 1e6)
    cal = load_calibration().force_beam
    late = [f for f in run.stub.of("FORCE_BEAM") if f.t_s > 0.8]
    readings = [(f.decode()["RawCounts"] - cal.offset_counts) * cal.span_n_per_count for f in late]
    true_mean = sum(truth[round(f.t_s, 6)].brake_force_n for f in late) / len(late)
    mean = sum(readings) / len(readings)
    assert mean == pytest.approx(true_mean + rig.sim.force_beam.offset_n, abs=1.0)  # offset until tared
    assert true_mean > 100.0


def test_heartbeats_report_state_ok_and_uptime() -> None:
    run = start(load_scenario())
    try:
        run.run_until(2.05)
    finally:
        run.close()
    for node in ("WHEEL_ENC", "ROLLER_ENC", "FORCE_BEAM", "VALVE", "DRIVE", "SAFETY"):
        frames = run.stub.of(f"HB_{node}")
        hb = [f.decode() for f in frames]
        first_s = start_delay_s(DB.get_message_by_name(f"HB_{node}")) or 0.1  # its phase (the DBC's)
        assert len(hb) == int((2.05 - first_s) / 0.1) + 1 >= 20
        assert all(h["State"] == 1 for h in hb)
        assert hb[-1]["UptimeS"] == int(frames[-1].t_s + 1e-9) >= 1  # whole seconds since boot


def _drive_stop(
    feedforward: bool, v_set_mps: float = 6.0, mass_kg: float = 96.0
) -> tuple[float, float, float]:
    """The drive alone on a roller of the rig's inertia (96 kg: 12 t at the rig's 1:5 scale): spin up to
    ``v_set_mps``, hold, then set-point 0. Returns (largest lag behind the reference while ramping up, lowest
    speed, final speed)."""
    from rigctl.config import load_rig_config
    from rigctl.sim.nodes.base import NodeContext
    from rigctl.sim.nodes.drive import DriveNode
    from rigctl.sim.plant import _drive_load_inertia_kgm2

    rig = load_rig_config()
    sim = rig.sim.model_copy(
        update={"drive": rig.sim.drive.model_copy(update={"inertia_feedforward": feedforward})}
    )
    j = _drive_load_inertia_kgm2(rig.plant, mass_kg)
    r = rig.plant.geometry.roller_radius_m
    ctx = NodeContext(
        dbc=DB,
        sim=sim,
        seed=1,
        roller_radius_m=r,
        wheel_radius_m=rig.plant.geometry.wheel_radius_m,
        drive_load_inertia_kgm2=j,
    )
    drive = DriveNode(ctx)
    omega, dt, lag, low = 0.0, 0.001, 0.0, 0.0
    t_stop = 2.0 + 1.5 * v_set_mps / drive.ramp_mps2
    for k in range(int((t_stop + 1.5 * v_set_mps / drive.ramp_mps2 + 2.0) / dt)):
        t = k * dt
        setpoint = v_set_mps if t < t_stop else 0.0
        drive.rigctl_hb_last_s = t  # rigctl alive
        drive.on_command("DRIVE_CMD", {"Enable": 1, "TorqueOff": 0, "SpeedSetpoint": setpoint}, t)
        torque = drive.update(t, omega, dt)
        omega += torque / j * dt
        v = omega * r
        if t < 2.0:
            lag = max(lag, drive.reference_mps - v)
        low = min(low, v)
    return lag, low, omega * r


def test_a_drive_stop_does_not_reverse_the_roller() -> None:
    """A ramp to set-point 0 ends with torque off at standstill (the drive's OFF1, as its e-stop SS1 does):
    the PI integral, which carried the ramp's decelerating torque, drove the roller backwards to −0.2 m/s.
    With the inertia feedforward the integral holds no ramp torque at all, and the spin-up follows the ramp
    closely."""
    lag_pi, low_pi, end_pi = _drive_stop(False)
    lag_ff, low_ff, end_ff = _drive_stop(True)
    for low, end in ((low_pi, end_pi), (low_ff, end_ff)):
        assert low > -0.006 and abs(end) < 0.006
    assert lag_ff < 0.5 * lag_pi


@pytest.mark.parametrize("mass_kg", [96.0, 160.0])
def test_a_drive_stop_ends_at_standstill_from_any_speed(mass_kg: float) -> None:
    """Whether the speed is inside the standstill window on the frame the reference reaches 0 depends on the
    phase of the ramp: from 100 km/h with 20 t it was not (the speed leads the reference by about a frame),
    the torque stayed on, the roller went back to −0.3 m/s and was let go turning at −0.025 m/s. The stop now
    ends once the speed reaches or passes 0 (12 of these 30 stops reversed to −0.2 m/s without that)."""
    bad = []
    for v_set_mps in [2.0 + 26.0 * i / 14 for i in range(15)]:
        _lag, low, end = _drive_stop(False, v_set_mps, mass_kg)
        if low < -0.01 or abs(end) > 0.01:
            bad.append((round(v_set_mps, 3), low, end))
    assert not bad


def test_each_message_goes_out_at_its_dbc_phase() -> None:
    """``GenMsgStartDelayTime``: a node's first frame of a message at its start delay (one cycle in where it
    has none), then one every cycle, so the 10 ms and 100 ms frames of the nodes do not all fall in one
    millisecond (docs/sim.md)."""
    from rigctl.can.dbc import cycle_time_s

    run = start(load_scenario())
    try:
        run.run_until(0.35)
    finally:
        run.close()
    seen = 0
    for m in DB.messages:
        times = [f.t_s for f in run.stub.of(m.name)]
        if "RIGCTL" in m.senders or not times:
            continue
        seen += 1
        cycle, delay = cycle_time_s(m), start_delay_s(m)
        first = delay if delay > 0 else cycle
        assert times == pytest.approx([first + n * cycle for n in range(len(times))], abs=1e-9), m.name
        assert len(times) == int((0.35 - first) / cycle + 1e-9) + 1, m.name
    assert seen >= 11  # every node's data message and heartbeat (the external ECU's are not simulated here)
    assert start_delay_s(DB.get_message_by_name("SAFETY_ESTOP")) == pytest.approx(0.003)
