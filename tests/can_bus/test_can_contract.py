"""The DBC contract: nodes, cycle times, limits, counters, priorities, enums, encoder resolution, bus load."""

from __future__ import annotations

import math

import pytest

from rigctl.can.dbc import (
    HEARTBEAT_NODES,
    NODES,
    bus_load,
    counts_per_rev,
    cycle_time_s,
    frame_bits_worst_case,
    load_dbc,
    value_choices,
)
from rigctl.drivers.safety import ControllerState, NodeState

DB = load_dbc()


def test_nodes() -> None:
    assert {n.name for n in DB.nodes} == set(NODES)
    for node in HEARTBEAT_NODES:
        assert DB.get_message_by_name(f"HB_{node}").senders == [node]
    assert DB.get_message_by_name("RIGCTL_HEARTBEAT").senders == ["RIGCTL"]


@pytest.mark.parametrize("msg", DB.messages, ids=lambda m: m.name)
def test_every_message_has_cycle_counter_limits(msg) -> None:  # type: ignore[no-untyped-def]
    assert cycle_time_s(msg) > 0
    names = [s.name for s in msg.signals]
    counter = msg.get_signal_by_name("Counter")
    assert counter.length == 4 and counter.minimum == 0 and counter.maximum == 15
    assert counter.start + counter.length == 8 * msg.length  # always the top nibble of the last byte
    for s in msg.signals:
        assert s.minimum is not None and s.maximum is not None, f"{msg.name}.{s.name} has no [min|max]"
    assert len(set(names)) == len(names)
    assert not msg.is_extended_frame


@pytest.mark.parametrize("msg", DB.messages, ids=lambda m: m.name)
def test_round_trip_at_limits(msg) -> None:  # type: ignore[no-untyped-def]
    for pick in (0.0, 0.37, 1.0):
        values = {}
        for s in msg.signals:
            v = s.minimum + pick * (s.maximum - s.minimum)
            values[s.name] = round((v - s.offset) / s.scale) * s.scale + s.offset
        data = msg.encode(values, strict=True)
        back = msg.decode(data, decode_choices=False)
        for name, v in values.items():
            assert back[name] == pytest.approx(v, abs=msg.get_signal_by_name(name).scale / 2)


def test_priorities_estop_then_commands_then_sensors_then_heartbeats() -> None:
    ids = {m.name: m.frame_id for m in DB.messages}
    assert ids["SAFETY_ESTOP"] == min(ids.values())
    commands = [ids["VALVE_CMD"], ids["DRIVE_CMD"]]
    sensors = [ids[n] for n in ("WHEEL_ENC", "ROLLER_ENC", "FORCE_BEAM", "VALVE_STATUS", "DRIVE_STATUS")]
    hbs = [ids[f"HB_{n}"] for n in HEARTBEAT_NODES]
    assert ids["RIGCTL_HEARTBEAT"] < min(commands)
    assert max(commands) < min(sensors) and max(sensors) < min(hbs)


def test_enums_match_dbc_value_tables() -> None:
    assert value_choices(DB, "RIGCTL_HEARTBEAT", "State") == {s.value: s.name for s in ControllerState}
    for node in HEARTBEAT_NODES:
        assert value_choices(DB, f"HB_{node}", "State") == {s.value: s.name for s in NodeState}


def test_valve_setpoint_limit_is_8_bar() -> None:
    sig = DB.get_message_by_name("VALVE_CMD").get_signal_by_name("PressureSetpoint")
    assert sig.maximum == 8.0 and sig.minimum == 0.0 and sig.unit == "bar"


def test_worst_case_frame_bits() -> None:
    assert frame_bits_worst_case(8) == 135
    assert frame_bits_worst_case(0) == 55
    assert frame_bits_worst_case(8, extended=True) == 160


def test_bus_load_under_60_percent() -> None:
    load = bus_load(DB, 1_000_000)
    assert 0.3 < load.total < 0.60
    assert load.total == pytest.approx(sum(m.bits * 1000 / m.cycle_ms for m in load.messages) / 1e6)


def test_encoder_resolution_resolves_0p1_percent_creepage() -> None:
    """At the slowest paper speed (6.2 m/s) a 4 ms window holds enough counts that quantisation noise on
    speed (0.41 count, and 0.41 µs on the latch time) is under a fifth of 0.1 % on both wheel and roller."""
    for name, radius_m in (("WHEEL_ENC", 0.092), ("ROLLER_ENC", 0.18)):
        cpr = counts_per_rev(DB, name)
        counts_per_s = 6.2 / radius_m / (2 * math.pi) * cpr
        window_s = max(0.004, 2 * cycle_time_s(DB.get_message_by_name(name)))
        rel_noise = math.hypot(0.41 / (counts_per_s * window_s), 0.41e-6 / window_s)
        assert rel_noise < 0.2e-3, name
