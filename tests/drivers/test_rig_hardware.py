"""RigHardware on a bus: routing, every validation rule, the transmit schedule, safety and heartbeats."""

from __future__ import annotations

import math

import can
import pytest
from drivers_backend import Backend

from rigctl.can.dbc import HEARTBEAT_NODES, heartbeat_message
from rigctl.drivers.hardware import RigCommand
from rigctl.drivers.safety import ControllerState


def test_round_trip_every_reading(backend: Backend) -> None:
    hw = backend.hardware()
    backend.send("WHEEL_ENC", Count=1000, TimestampUs=1000)
    backend.send("ROLLER_ENC", Count=2000, TimestampUs=1000)
    backend.send("FORCE_BEAM", RawCounts=-12345)
    backend.send("VALVE_STATUS", Pressure=4.321, SupplyOk=1)
    backend.send("DRIVE_STATUS", Speed=-1.234, Torque=12.5, Enabled=1, AtSpeed=1)
    backend.send("SAFETY_ESTOP", EstopActive=1, SrcButton=1)
    for node in HEARTBEAT_NODES:
        backend.send(heartbeat_message(node), State=1, Errors=3)
    r = hw.read(0.001)
    assert r.frames_read == 6 + len(HEARTBEAT_NODES)
    assert r.wheel.count == 1000 and r.roller.count == 2000
    assert r.force.raw_counts == -12345
    assert r.force.force_n == pytest.approx(-12.345)
    assert r.valve.pressure_bar == pytest.approx(4.321) and r.valve.supply_ok and r.valve.valid
    assert r.drive.speed_mps == pytest.approx(-1.234) and r.drive.torque_nm == pytest.approx(12.5)
    assert r.drive.enabled and r.drive.at_speed and not r.drive.fault
    assert r.safety.estop and r.safety.sources.button and not r.safety.sources.guard
    assert r.safety.all_alive and r.safety.node_states["VALVE"] == 1 and r.safety.node_errors["DRIVE"] == 3
    assert r.bus.unknown_ids == 0 and r.bus.ok


def test_wrong_dlc_is_rejected_and_counted(backend: Backend) -> None:
    hw = backend.hardware()
    good = backend.frame("VALVE_STATUS", Pressure=2.0)
    short = can.Message(arbitration_id=good.arbitration_id, data=good.data[:3], is_extended_id=False)
    backend.send_raw(short)
    r = hw.read(0.001)
    assert r.valve.errors == 1 and not r.valve.valid and math.isnan(r.valve.pressure_bar)
    assert hw.valve.rx.stats.dlc_errors == 1


def test_counter_jump_counted_repeat_rejected(backend: Backend) -> None:
    hw = backend.hardware()
    backend.send("VALVE_STATUS", counter=3, Pressure=2.0)
    backend.send("VALVE_STATUS", counter=4, Pressure=2.1)
    r = hw.read(0.001)
    assert r.valve.counter_errors == 0 and not r.valve.counter_error
    backend.send("VALVE_STATUS", counter=9, Pressure=2.2)  # 5..8 lost: counted, value still good
    r = hw.read(0.002)
    assert r.valve.counter_errors == 1 and r.valve.counter_error
    assert r.valve.pressure_bar == pytest.approx(2.2)
    backend.send("VALVE_STATUS", counter=9, Pressure=5.0)  # frozen sender: rejected
    r = hw.read(0.003)
    assert r.valve.counter_errors == 2 and r.valve.errors == 1
    assert r.valve.pressure_bar == pytest.approx(2.2)
    backend.send("VALVE_STATUS", counter=10, Pressure=2.3)
    r = hw.read(0.004)
    assert not r.valve.counter_error and r.valve.pressure_bar == pytest.approx(2.3)
    backend.send("VALVE_STATUS", counter=15, Pressure=2.3)
    backend.send("VALVE_STATUS", counter=0, Pressure=2.3)  # 15 → 0 is the wrap, not a jump
    assert hw.read(0.005).valve.counter_errors == 3


def test_out_of_range_is_rejected(backend: Backend) -> None:
    hw = backend.hardware()
    m = backend.db.get_message_by_name("VALVE_STATUS")
    data = bytearray(
        m.encode(
            {
                "Pressure": 2.0,
                "SupplyOk": 1,
                "Vented": 0,
                "FaultCoil": 0,
                "FaultSensor": 0,
                "FaultTracking": 0,
                "CmdTimeout": 0,
                "Counter": 0,
            }
        )
    )
    data[0:2] = (20_000).to_bytes(2, "little")  # 20 bar: above the DBC's 10 bar
    backend.send_raw(can.Message(arbitration_id=m.frame_id, data=data, is_extended_id=False))
    r = hw.read(0.001)
    assert hw.valve.rx.stats.range_errors == 1 and not r.valve.valid and math.isnan(r.valve.pressure_bar)
    backend.send("DRIVE_STATUS", Speed=65.0)  # ±60 m/s in the DBC; 65 fits the int16 but is out of range
    assert hw.read(0.002).drive.errors == 1


def test_stale_after_factor_times_cycle(backend: Backend) -> None:
    hw = backend.hardware(stale_factor=2.5)
    backend.send("VALVE_STATUS", Pressure=1.5)  # cycle 2 ms → stale after 5 ms
    assert not hw.read(1.000).valve.stale
    assert not hw.read(1.005).valve.stale
    r = hw.read(1.0051)
    assert r.valve.stale and not r.valve.valid
    assert hw.valve.rx.stats.stale_events == 1
    assert hw.read(1.0052).valve.stale and hw.valve.rx.stats.stale_events == 1
    # never received is stale too
    assert r.force.stale and r.wheel.stale and r.safety.stale
    assert not any(r.safety.heartbeats.values())


def test_unknown_ids_counted_never_raise(backend: Backend) -> None:
    hw = backend.hardware(kernel_filters=False)
    backend.send_raw(can.Message(arbitration_id=0x555, data=b"\x01\x02", is_extended_id=False))
    backend.send_raw(
        can.Message(arbitration_id=0x230, data=b"\x00" * 4, is_extended_id=True)
    )  # wrong ID type
    backend.send_raw(can.Message(arbitration_id=0x230, is_remote_frame=True, dlc=4, is_extended_id=False))
    r = hw.read(0.001)
    assert r.bus.unknown_ids == 3 and r.valve.frames == 0


def test_transmit_schedule_counters_and_limits(backend: Backend) -> None:
    hw = backend.hardware()
    cmd = RigCommand(
        pressure_cmd_bar=12.0,
        drive_enable=True,
        drive_speed_setpoint_mps=12.42,
        drive_torque_off=False,
        controller_state=int(ControllerState.SPINUP),
    )
    for k in range(10):
        hw.write(cmd, k * 0.001)
    frames = backend.drain_plant()
    by_name: dict[str, list[dict[str, float]]] = {}
    for f in frames:
        m = backend.db.get_message_by_frame_id(f.arbitration_id)
        by_name.setdefault(m.name, []).append(m.decode(f.data, decode_choices=False))
    assert len(by_name["VALVE_CMD"]) == 10  # 1 ms
    assert len(by_name["DRIVE_CMD"]) == 1  # 10 ms
    assert len(by_name["RIGCTL_HEARTBEAT"]) == 2  # 10 ms, phase 7 ms (GenMsgStartDelayTime): 0, 7 ms
    assert [v["Counter"] for v in by_name["VALVE_CMD"]] == list(range(10))
    assert all(v["PressureSetpoint"] == pytest.approx(8.0) and v["Vent"] == 0 for v in by_name["VALVE_CMD"])
    d = by_name["DRIVE_CMD"][0]
    assert d["Enable"] == 1 and d["TorqueOff"] == 0 and d["SpeedSetpoint"] == pytest.approx(12.42)
    assert by_name["RIGCTL_HEARTBEAT"][0]["State"] == int(ControllerState.SPINUP)
    # a safety-relevant change goes out at once, not at the next 10 ms slot
    hw.write(
        RigCommand(drive_torque_off=True, estop_request=True, controller_state=int(ControllerState.SAFE)),
        0.0105,
    )
    later = {backend.db.get_message_by_frame_id(f.arbitration_id).name: f for f in backend.drain_plant()}
    drive = backend.db.decode_message("DRIVE_CMD", later["DRIVE_CMD"].data)
    hb = backend.db.decode_message("RIGCTL_HEARTBEAT", later["RIGCTL_HEARTBEAT"].data, decode_choices=False)
    assert drive["TorqueOff"] == 1 and drive["Enable"] == 0
    assert hb["EstopRequest"] == 1 and hb["State"] == int(ControllerState.SAFE)
    assert backend.db.decode_message("VALVE_CMD", later["VALVE_CMD"].data)["Vent"] == 1


def test_late_loop_skips_never_bursts(backend: Backend) -> None:
    hw = backend.hardware()
    hw.write(RigCommand(), 0.0)
    backend.drain_plant()
    hw.write(RigCommand(), 0.050)  # 50 ms late: one frame of each, not five drive frames
    names = [backend.db.get_message_by_frame_id(f.arbitration_id).name for f in backend.drain_plant()]
    assert sorted(names) == ["DRIVE_CMD", "RIGCTL_HEARTBEAT", "VALVE_CMD"]


def test_heartbeats_alive_and_lost(backend: Backend) -> None:
    hw = backend.hardware()
    for node in HEARTBEAT_NODES:
        backend.send(heartbeat_message(node), State=1)
    assert hw.read(0.0).safety.all_alive
    backend.send(heartbeat_message("VALVE"), State=3)
    r = hw.read(0.2)  # 100 ms cycle × 2.5 = 250 ms
    assert r.safety.heartbeats["VALVE"] and r.safety.node_states["VALVE"] == 3
    r = hw.read(0.2501)
    assert not r.safety.heartbeats["DRIVE"] and r.safety.heartbeats["VALVE"]


def test_on_frame_tap_sees_rx_and_tx(backend: Backend) -> None:
    seen: list[tuple[int, str]] = []
    hw = backend.hardware(on_frame=lambda m, d: seen.append((m.arbitration_id, d)))
    backend.send("FORCE_BEAM", RawCounts=5)
    hw.read(0.0)
    hw.write(RigCommand(), 0.0)
    assert (0x210, "rx") in seen
    assert {fid for fid, d in seen if d == "tx"} == {0x018, 0x100, 0x110}


def test_stale_floor_delays_staleness(backend: Backend) -> None:
    hw = backend.hardware(stale_factor=2.5)
    hw.valve.rx.set_stale_floor(0.02)
    backend.send("VALVE_STATUS", Pressure=1.5)
    hw.read(1.0)
    assert not hw.read(1.019).valve.stale
    assert hw.read(1.0201).valve.stale


@pytest.mark.parametrize("backend", ["virtual"], indirect=True)  # timing-free traffic: the virtual bus alone
def test_safety_reading_equals_the_plain_judgement_on_random_traffic(backend: Backend) -> None:
    """The safety driver keeps its heartbeat judgement and the heartbeats' part of the reading between
    heartbeat frames (``Safety._heartbeats_alive``, ``reading``): on random traffic (heartbeats of random
    nodes, some with wrong or repeated counters, SAFETY_ESTOP frames, gaps past the heartbeats' limit) every
    reading equals what the channels say plainly, and each channel counts one stale event per fresh → stale
    flip of its judgement."""
    import random

    rng = random.Random(7)
    hw = backend.hardware()
    chans = hw.safety.hb
    flips = dict.fromkeys(HEARTBEAT_NODES, 0)
    was = dict.fromkeys(HEARTBEAT_NODES, False)
    states = dict.fromkeys(HEARTBEAT_NODES, 0)
    errors = dict.fromkeys(HEARTBEAT_NODES, 0)
    t = 0.0
    for _ in range(3000):
        t += rng.choice((0.001, 0.001, 0.001, 0.01, 0.3))
        for _ in range(rng.choice((0, 0, 0, 1, 2))):
            node = rng.choice(HEARTBEAT_NODES)
            bad = rng.random() < 0.05
            name = heartbeat_message(node)
            counter = backend.counters.get(name, 0) if bad else None  # a repeat: rejected
            st, er = rng.randrange(4), rng.randrange(8)
            backend.send_raw(backend.frame(name, counter=counter, State=st, Errors=er))
            if not bad:
                states[node], errors[node] = st, er
        if rng.random() < 0.1:
            backend.send("SAFETY_ESTOP")
        r = hw.read(t).safety
        for node, ch in chans.items():
            alive = t - ch.stats.last_rx_s <= ch.stale_after_s
            assert r.heartbeats[node] is alive, (t, node)
            if was[node] and not alive:
                flips[node] += 1
            was[node] = alive
            if ch.stats.accepted:
                assert r.node_states[node] == states[node] and r.node_errors[node] == errors[node]
        assert r.all_alive == all(was.values())
        rx = hw.safety.rx
        assert r.counter_errors == rx.stats.counter_errors + sum(
            c.stats.counter_errors for c in chans.values()
        )
        assert r.errors == rx.stats.rejected + sum(c.stats.rejected for c in chans.values())
        assert r.counter_fault == (rx.counter_fault or any(c.counter_fault for c in chans.values()))
    for node, ch in chans.items():
        assert ch.stats.stale_events == flips[node], node
    assert sum(flips.values()) > 20


def test_ecu_reading_without_an_ecu_is_kept_until_its_frames_come(backend: Backend) -> None:
    """No ECU expected: the WSP ECU's reading is the same object from cycle to cycle (built once, not every
    cycle), and a frame of the ECU's (a stray one) is in the next reading, field for field."""
    from rigctl.drivers.wsp_ecu import EcuReading

    hw = backend.hardware()
    a, b = hw.read(0.001).ecu, hw.read(0.002).ecu
    assert a is b and a.valid and not a.expected and a.commands == 0
    backend.send("WSP_COMMAND", PressureCmd=2.5, Active=1)
    backend.send("HB_WSP_ECU", State=1)
    e = hw.ecu
    c = hw.read(0.003).ecu
    assert c is not a and c.commands == 1 and c.state == 1
    assert c == EcuReading(e.last_cmd_s, e.pressure_cmd_bar, e.active, e.counter, e.commands, True, e.state,
                           False, True, False)  # fmt: skip
    assert c.pressure_cmd_bar == pytest.approx(2.5) and c.active
    assert hw.read(0.004).ecu is c
