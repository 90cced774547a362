"""Valve clamping and slew limit, force-beam calibration and tare, drive command, calibration file."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import pytest
from drivers_backend import Backend
from hypothesis import given
from hypothesis import strategies as st

from rigctl.base.errors import ConfigError
from rigctl.can.calibration import (
    Calibration,
    ForceBeamCalibration,
    ValveCalibration,
    ValvePoint,
    load_calibration,
    save_calibration,
)
from rigctl.can.dbc import load_dbc
from rigctl.drivers.hardware import RigCommand
from rigctl.drivers.valve import Valve, clamp_pressure_command


@pytest.mark.parametrize(
    ("asked", "sent", "vent"),
    [
        (0.0, 0.0, True),
        (-3.0, 0.0, True),
        (0.5, 0.0, True),
        (0.999, 0.0, True),
        (1.0, 1.0, False),
        (4.2, 4.2, False),
        (8.0, 8.0, False),
        (8.01, 8.0, False),
        (100.0, 8.0, False),
        (math.nan, 0.0, True),
        (math.inf, 0.0, True),  # not a number to regulate to: vents, as the interlocks do (one law)
        (-math.inf, 0.0, True),
    ],
)
def test_valve_law(asked: float, sent: float, vent: bool) -> None:
    from rigctl.can.limits import VALVE

    assert VALVE.limit(asked) == sent  # the driver's law is the contract's (rigctl.can.limits)
    sp = clamp_pressure_command(asked)
    assert sp.setpoint_bar == sent and sp.vent is vent


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_valve_never_above_8_never_between_0_and_1(p: float) -> None:
    sp = clamp_pressure_command(p)
    assert (sp.vent and sp.setpoint_bar == 0.0) or (not sp.vent and 1.0 <= sp.setpoint_bar <= 8.0)


@given(st.floats(allow_nan=True, allow_infinity=True) | st.integers(-10, 10))
def test_valve_regulated_setpoint_built_fast_equals_the_constructor(p: float) -> None:
    """``clamp_pressure_command``'s regulated set-point, built through the slots' setters: every field as
    ``ValveSetpoint(p, False, False)`` gives (the same float object, eq and hash), still frozen."""
    import dataclasses

    from rigctl.drivers import valve

    assert valve._FAST_SETPOINT  # the pure-Python build takes the fast path (a compiled one the constructor)
    sp = clamp_pressure_command(p)
    if sp.vent or sp.clamped:
        return
    ref = valve.ValveSetpoint(p, False, False)
    assert sp == ref and hash(sp) == hash(ref) and type(sp) is valve.ValveSetpoint
    assert all(getattr(sp, f.name) is getattr(ref, f.name) for f in dataclasses.fields(ref))
    with pytest.raises(dataclasses.FrozenInstanceError):
        sp.vent = True  # type: ignore[misc]


def test_valve_frames_on_the_bus_are_clamped(backend: Backend) -> None:
    hw = backend.hardware()
    for k, p in enumerate([9.5, 0.4, 3.3]):
        hw.write(RigCommand(pressure_cmd_bar=p), k * 0.001)
    got = [
        backend.db.decode_message("VALVE_CMD", f.data)
        for f in backend.drain_plant()
        if f.arbitration_id == 0x100
    ]
    assert [(g["PressureSetpoint"], g["Vent"]) for g in got] == [(8.0, 0), (0.0, 1), (pytest.approx(3.3), 0)]
    assert hw.valve.clamp_events == 2


def test_valve_rate_limit_rises_slowly_vents_at_once() -> None:
    v = Valve(load_dbc(), rate_limit_bar_per_s=100.0)
    sps = [v.shape(8.0, k * 0.001).setpoint_bar for k in range(80)]
    assert sps[0] == 1.0  # from vent: the lowest regulated pressure, then 0.1 bar per ms
    assert sps[1] == pytest.approx(1.1)
    assert all(b - a <= 0.1 + 1e-9 for a, b in itertools.pairwise(sps))
    assert sps[-1] == pytest.approx(8.0)
    assert v.shape(0.0, 0.081).vent  # venting is never slew-limited


def test_valve_characteristic_is_inverted() -> None:
    cal = ValveCalibration(
        characteristic=[
            ValvePoint(setpoint_bar=1.0, measured_bar=0.9),
            ValvePoint(setpoint_bar=8.0, measured_bar=7.6),
        ]
    )
    v = Valve(load_dbc(), cal)
    assert v.shape(4.25, 0.0).setpoint_bar == pytest.approx(4.5)  # measured 4.25 ← set-point 4.5


def test_valve_status_faults(backend: Backend) -> None:
    hw = backend.hardware()
    backend.send("VALVE_STATUS", Pressure=3.0, FaultTracking=1, SupplyOk=1)
    r = hw.read(0.0).valve
    assert r.fault and r.fault_tracking and r.valid  # the pressure reading itself is still good
    backend.send("VALVE_STATUS", Pressure=3.0, FaultSensor=1)
    assert not hw.read(0.001).valve.valid


def test_force_calibration_and_tare(backend: Backend) -> None:
    cal = Calibration(force_beam=ForceBeamCalibration(offset_counts=1000, span_n_per_count=0.002))
    hw = backend.hardware(calibration=cal)
    hw.force.begin_tare()
    for raw in (3000, 3100, 2900):  # 4 N ± 0.2 N offset at zero pressure
        backend.send("FORCE_BEAM", RawCounts=raw)
        hw.read(0.0)
    assert hw.force.end_tare() == pytest.approx(4.0)
    backend.send("FORCE_BEAM", RawCounts=1000 + 150_000)  # 300 N + the 0 N → reads 300 - 4
    r = hw.read(0.001).force
    assert r.force_n == pytest.approx(296.0) and r.tare_n == pytest.approx(4.0) and r.valid
    backend.send("FORCE_BEAM", RawCounts=1000 + 150_000, Overload=1)
    assert not hw.read(0.002).force.valid
    backend.send("FORCE_BEAM", RawCounts=2_000_000)  # 4000 N: > 1.5 × rated 2000 N
    r = hw.read(0.003).force
    assert r.implausible and not r.valid


def test_tare_without_frames_keeps_tare(backend: Backend) -> None:
    hw = backend.hardware()
    hw.force.begin_tare()
    assert hw.force.end_tare() is None and hw.force.tare_n == 0.0


def test_drive_command_clamped_and_nan_coasts(backend: Backend) -> None:
    hw = backend.hardware()
    hw.write(RigCommand(drive_enable=True, drive_torque_off=False, drive_speed_setpoint_mps=80.0), 0.0)
    hw.write(RigCommand(drive_enable=True, drive_torque_off=False, drive_speed_setpoint_mps=math.nan), 0.01)
    got = [
        backend.db.decode_message("DRIVE_CMD", f.data)
        for f in backend.drain_plant()
        if f.arbitration_id == 0x110
    ]
    assert got[0]["SpeedSetpoint"] == pytest.approx(50.0) and got[0]["Enable"] == 1
    assert got[1]["TorqueOff"] == 1 and got[1]["Enable"] == 0 and got[1]["SpeedSetpoint"] == 0


def test_shipped_calibration_loads_and_round_trips(tmp_path: Path) -> None:
    cal = load_calibration()
    assert cal.force_beam.span_n_per_count > 0
    p = save_calibration(
        cal.model_copy(
            update={
                "valve": ValveCalibration(
                    characteristic=[
                        ValvePoint(setpoint_bar=1, measured_bar=0.95),
                        ValvePoint(setpoint_bar=8, measured_bar=7.9),
                    ]
                )
            }
        ),
        tmp_path / "cal.yaml",
    )
    assert load_calibration(p).valve.characteristic[1].measured_bar == 7.9


def test_bad_calibration_names_the_field(tmp_path: Path) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text("force_beam:\n  span_n_per_count: -1\n")
    with pytest.raises(ConfigError, match=r"force_beam\.span_n_per_count"):
        load_calibration(p)
    p.write_text(
        "valve:\n  characteristic: [{setpoint_bar: 2, measured_bar: 2}, {setpoint_bar: 1, measured_bar: 3}]\n"
    )
    with pytest.raises(ConfigError, match="increasing"):
        load_calibration(p)


def _shape_as_before(v: Valve, p_bar: float, now_s: float) -> object:
    """``Valve.shape`` of main before the seventh speed pass (no vent shortcut), on ``v``'s state."""
    from rigctl.drivers.valve import MAX_PRESSURE_BAR, MIN_REGULATED_BAR, ValveSetpoint

    last = v.last
    r = v.rate_limit_bar_per_s
    if (
        r is None
        and v._inv is None
        and p_bar == last.setpoint_bar
        and type(p_bar) is type(last.setpoint_bar)
        and not (last.vent or last.clamped)
    ):
        v._last_t_s = now_s
        return last
    sp = clamp_pressure_command(p_bar)
    if not sp.vent and v._inv is not None:
        import numpy as np

        meas, cmd = v._inv
        target = float(np.interp(sp.setpoint_bar, meas, cmd))
        sp = ValveSetpoint(min(max(target, MIN_REGULATED_BAR), MAX_PRESSURE_BAR), False, sp.clamped)
    if r is not None and not sp.vent:
        dt = now_s - v._last_t_s
        prev = v.last.setpoint_bar if not v.last.vent else 0.0
        step = r * dt if dt == dt and dt > 0.0 else 0.0
        p = sp.setpoint_bar
        limited = min(max(p, prev - step), prev + step)
        if limited != p:
            sp = ValveSetpoint(max(limited, MIN_REGULATED_BAR), False, clamped=True)
    if sp.clamped:
        v.clamp_events += 1
    v.last = sp
    v._last_t_s = now_s
    return sp


@pytest.mark.parametrize("config", ["plain", "rate", "characteristic"])
def test_valve_shape_vent_shortcut_equals_the_full_law(config: str) -> None:
    """The vent request's shortcut (seventh speed pass) gives what the whole law gives — the same set-point
    object, clamp count and slew-limit time — whatever came before it and in every valve config."""
    import random

    cal = ValveCalibration(
        characteristic=[
            ValvePoint(setpoint_bar=1.0, measured_bar=0.9),
            ValvePoint(setpoint_bar=8.0, measured_bar=7.6),
        ]
    )
    kw: dict[str, object] = {"rate_limit_bar_per_s": 100.0} if config == "rate" else {}
    fast = Valve(load_dbc(), cal if config == "characteristic" else None, **kw)  # type: ignore[arg-type]
    ref = Valve(load_dbc(), cal if config == "characteristic" else None, **kw)  # type: ignore[arg-type]
    rng = random.Random(7)
    t = 0.0
    vents = 0
    for _ in range(3000):
        t += rng.choice((0.001, 0.001, 0.0, 0.004))
        p = rng.choice(
            (
                0.0,
                0.0,
                -0.0,
                0,
                False,
                -3.0,
                -math.inf,
                0.5,
                1.0,
                4.0,
                4.0,
                9.0,
                math.nan,
                rng.uniform(0.0, 8.0),
            )
        )
        vents += p == 0.0
        a, b = fast.shape(p, t), _shape_as_before(ref, p, t)
        assert a is b or a == b, (p, a, b)
        assert (fast.last, fast._last_t_s, fast.clamp_events) == (ref.last, ref._last_t_s, ref.clamp_events)
    assert vents > 1000


def test_force_status_bits_each_reach_the_reading(backend: Backend) -> None:
    """Every combination of the force beam's three status bits, and clear again, in the reading (the clear
    frame's shared tuple, seventh speed pass, included)."""
    hw = backend.hardware()
    for k, bits in enumerate([*itertools.product((0, 1), repeat=3), (0, 0, 0)]):
        ov, af, sat = bits
        backend.send("FORCE_BEAM", RawCounts=1000 + k, Overload=ov, AmpFault=af, AdcSaturated=sat)
        r = hw.read(0.001 * (k + 1)).force
        assert (r.overload, r.amp_fault, r.adc_saturated) == (bool(ov), bool(af), bool(sat))
        assert r.valid is not any(bits)


def test_readings_builder_equals_the_constructor() -> None:
    """The generated readings builder (``object.__new__`` and slot stores where ``RigReadings`` is a plain slots
    class, the constructor in a compiled build) gives what ``RigReadings(...)`` gives, the readers called once
    each, in field order."""
    from rigctl.base.build import compiled_modules
    from rigctl.can.faults import BusHealth
    from rigctl.drivers import hardware as hwmod

    if "rigctl.drivers.hardware" in compiled_modules():
        pytest.skip("a compiled build's native RigReadings takes typed fields only")
    calls: list[int] = []

    def reader(i: int) -> Any:
        def read(now_s: float) -> object:
            calls.append(i)
            return ("reading", i, now_s)

        return read

    readers = tuple(reader(i) for i in range(len(hwmod._DEVICE_FIELDS)))
    bus = BusHealth(frames_rx=3)
    rr = hwmod._build_readings(1.5, readers, bus, 4)
    assert calls == list(range(len(readers)))
    want = hwmod.RigReadings(1.5, *(("reading", i, 1.5) for i in range(len(readers))), bus, 4)  # type: ignore[arg-type, misc]
    assert type(rr) is hwmod.RigReadings and rr == want and rr.bus is bus
