"""One home per rig constant: the valve range, encoder resolution and cycle times come from the DBC, and the
start-up check refuses a rig configuration that disagrees with it."""

from __future__ import annotations

import math
from pathlib import Path

import cantools
import pytest

from rigctl.base.errors import ConfigError
from rigctl.can.dbc import counts_per_rev, cycle_time_s, load_dbc
from rigctl.can.limits import (
    VALVE,
    VALVE_MAX_BAR,
    VALVE_MIN_BAR,
    ValveRange,
    check_rig_against_dbc,
    frames_per_cycle,
    valve_range,
)
from rigctl.config import RigConfig

DB = load_dbc()


def test_valve_range_is_the_dbc_s() -> None:
    sig = DB.get_message_by_name("VALVE_CMD").get_signal_by_name("PressureSetpoint")
    assert (VALVE_MIN_BAR, VALVE_MAX_BAR) == (1.0, float(sig.maximum)) == (1.0, 8.0)
    assert valve_range(DB) == VALVE == ValveRange(1.0, 8.0)


@pytest.mark.parametrize(
    ("asked", "limited"),
    [
        (0.0, 0.0),
        (0.99, 0.0),
        (1.0, 1.0),
        (5.5, 5.5),
        (8.0, 8.0),
        (9.0, 8.0),
        (-1.0, 0.0),
        (math.nan, 0.0),
        (math.inf, 0.0),
        (-math.inf, 0.0),
    ],
)
def test_valve_limit(asked: float, limited: float) -> None:
    assert VALVE.limit(asked) == limited
    assert VALVE.regulates(asked) == (1.0 <= asked <= 8.0)


def test_every_valve_clamp_uses_the_one_range() -> None:
    """The interlocks, the driver, the manoeuvre and calibration validators and the simulated valve
    controller all use rigctl.can.limits (none keeps its own 1.0 / 8.0)."""
    from rigctl.can.calibration import ValvePoint
    from rigctl.control import interlocks, manoeuvre
    from rigctl.drivers import valve

    assert interlocks.limit_pressure_bar == VALVE.limit
    assert manoeuvre.VALVE_MAX_BAR is VALVE_MAX_BAR and interlocks.VALVE_MIN_BAR is VALVE_MIN_BAR
    assert (VALVE.min_regulated_bar, VALVE.max_bar) == (valve.MIN_REGULATED_BAR, valve.MAX_PRESSURE_BAR)
    with pytest.raises(ValueError):
        ValvePoint(setpoint_bar=VALVE_MAX_BAR + 0.1, measured_bar=5.0)


def test_a_dbc_without_the_regulated_minimum_is_refused() -> None:
    db = cantools.database.load_string(
        'VERSION ""\nBS_:\nBU_: RIGCTL VALVE\nBO_ 256 VALVE_CMD: 2 RIGCTL\n'
        ' SG_ PressureSetpoint : 0|16@1+ (0.001,0) [0|8] "bar" VALVE\n',
        database_format="dbc",
    )
    with pytest.raises(ConfigError, match="RegulatedMin"):
        valve_range(db)  # type: ignore[arg-type]


def test_harness_encoders_are_the_dbc_s() -> None:
    from rigctl.campaign.harness import HarnessSensors

    s = HarnessSensors()
    assert s.roller_encoder == (counts_per_rev(DB, "ROLLER_ENC"), 0.002) and s.roller_encoder[0] == 131072
    assert s.wheel_encoder == (counts_per_rev(DB, "WHEEL_ENC"), 0.001) and s.wheel_encoder[0] == 65536


def _check(rig: RigConfig, *, sim: bool = True) -> None:
    check_rig_against_dbc(
        DB,
        loop_rate_hz=rig.loop.rate_hz,
        sim_frame_s=rig.sim.frame_s if sim else None,
        plant_valve_bar=(rig.plant.valve.min_regulated_bar, rig.plant.valve.max_regulated_bar),
    )


def test_shipped_rig_agrees_with_its_dbc() -> None:
    from rigctl.config import load_rig_config

    _check(load_rig_config())


def test_loop_slower_than_the_fastest_command_is_refused() -> None:
    rig = RigConfig.model_validate({"loop": {"rate_hz": 500.0}})
    with pytest.raises(
        ConfigError, match=r"loop\.rate_hz: 500 Hz is slower than the 1 ms cycle of VALVE_CMD"
    ):
        _check(rig)


def test_plant_frame_that_does_not_divide_a_sensor_cycle_is_refused() -> None:
    rig = RigConfig.model_validate({"sim": {"frame_s": 0.003}})
    with pytest.raises(ConfigError, match=r"sim\.frame_s: 0\.003 s does not divide"):
        _check(rig)
    _check(rig, sim=False)  # the rig itself has no plant frame
    assert frames_per_cycle(DB.get_message_by_name("ROLLER_ENC"), 0.001) == 2
    assert frames_per_cycle(DB.get_message_by_name("HB_VALVE"), 0.0005) == 200
    assert cycle_time_s(DB.get_message_by_name("ROLLER_ENC")) == 0.002


def test_plant_valve_that_is_not_the_contract_s_is_refused() -> None:
    rig = RigConfig.model_validate({"plant": {"valve": {"max_regulated_bar": 10.0}}})
    with pytest.raises(
        ConfigError, match=r"plant\.valve: .* 1/10 bar disagree with the DBC's valve range 1–8"
    ):
        _check(rig)


def test_open_backend_runs_the_check() -> None:
    from rigctl.control.backend import open_backend

    rig = RigConfig.model_validate({"loop": {"rate_hz": 200.0}})
    with pytest.raises(ConfigError, match=r"loop\.rate_hz"):
        open_backend(rig, kind="sim", clock="lockstep")


def test_the_start_up_check_names_the_rig_file(tmp_path: Path) -> None:
    """A rig file that loads but contradicts its DBC is refused at start-up; the error names the file, as a
    load error does (a config fuzz found this message without it)."""
    import yaml

    from rigctl.config import load_rig_config
    from rigctl.control.backend import open_backend

    file = tmp_path / "rig.yaml"
    file.write_text(yaml.safe_dump({"plant": {"valve": {"min_regulated_bar": 0.5}}}))
    rig = load_rig_config(file)
    assert rig.source == file
    with pytest.raises(ConfigError) as e:
        open_backend(rig, kind="sim", clock="lockstep")
    assert str(e.value).startswith(f"{file}: plant.valve: min_regulated_bar/max_regulated_bar 0.5/8 bar")
    assert RigConfig().source is None  # built in code: no file to name


def test_stale_factor_and_vented_threshold_have_one_home() -> None:
    import inspect

    from rigctl.can.limits import DEFAULT_STALE_FACTOR, VENTED_BAR
    from rigctl.can.validate import RxChannel
    from rigctl.config import SafetyConfig
    from rigctl.control.phases import Sequencer

    assert SafetyConfig().stale_factor == DEFAULT_STALE_FACTOR
    assert SafetyConfig().preflight_max_pressure_bar == VENTED_BAR
    assert inspect.signature(RxChannel).parameters["stale_factor"].default == DEFAULT_STALE_FACTOR
    assert inspect.signature(Sequencer).parameters["release_vented_bar"].default == VENTED_BAR


@pytest.mark.parametrize("clock", ["lockstep", "realtime"])
def test_simulated_backend_uses_the_rigs_dbc_on_rigctls_side_too(tmp_path: Path, clock: str) -> None:
    """rig.can.dbc is the contract of both sides: with a DBC of its own (here every cycle time × 10, as the
    vcan tests' slow motion), the simulated plant's nodes and rigctl's drivers read the same file — rigctl's
    staleness limits follow its cycle times, not the shipped DBC's (the start delays scaled with them)."""
    import re

    from rigctl.base.paths import dbc_path
    from rigctl.control.backend import open_backend

    slow = tmp_path / "slow.dbc"
    slow.write_text(
        re.sub(
            r'^(BA_ "GenMsg(?:CycleTime|StartDelayTime)" BO_ \d+ )(\d+);',
            lambda m: f"{m.group(1)}{int(m.group(2)) * 10};",
            dbc_path().read_text(),
            flags=re.MULTILINE,
        )
    )
    rig = RigConfig.model_validate(
        {"can": {"dbc": str(slow)}, "loop": {"rate_hz": 100.0}, "sim": {"frame_s": 0.01}}
    )
    backend = open_backend(rig, kind="sim", clock=clock)  # type: ignore[arg-type]
    try:
        shipped_s = cycle_time_s(DB.get_message_by_name("WHEEL_ENC"))
        assert cycle_time_s(backend.hw.db.get_message_by_name("WHEEL_ENC")) == pytest.approx(10 * shipped_s)
        assert cycle_time_s(backend.plant.dbc.get_message_by_name("WHEEL_ENC")) == pytest.approx(
            10 * shipped_s
        )
        # the driver's own channel, which its staleness limit is made from
        assert backend.hw.wheel.rx.cycle_s == pytest.approx(10 * shipped_s)
    finally:
        backend.close()


def test_start_delays_are_whole_frames_below_the_cycle(tmp_path: Path) -> None:
    """``GenMsgStartDelayTime`` (a message's phase, ms): in whole model frames and shorter than its cycle,
    else a ConfigError naming the message; absent, 0."""
    from rigctl.can.dbc import start_delay_s
    from rigctl.can.limits import start_delay_frames

    estop = DB.get_message_by_name("SAFETY_ESTOP")
    assert start_delay_frames(estop, 0.001) == 3
    assert start_delay_frames(estop, 0.0005) == 6
    assert start_delay_s(DB.get_message_by_name("DRIVE_STATUS")) == 0.0
    assert start_delay_frames(DB.get_message_by_name("DRIVE_STATUS"), 0.001) == 0
    with pytest.raises(
        ConfigError, match=r"sim\.frame_s: 0\.002 s does not divide the 3 ms start delay of SAFETY_ESTOP"
    ):
        start_delay_frames(estop, 0.002)
    text = (Path(__file__).resolve().parents[2] / "drivers" / "rig.dbc").read_text()
    late = tmp_path / "late.dbc"
    late.write_text(
        text.replace('BA_ "GenMsgStartDelayTime" BO_ 16 3;', 'BA_ "GenMsgStartDelayTime" BO_ 16 10;')
    )
    db = cantools.database.load_file(str(late), database_format="dbc", strict=True)
    with pytest.raises(
        ConfigError, match=r"SAFETY_ESTOP: its 10 ms start delay .* not shorter than its 10 ms cycle"
    ):
        check_rig_against_dbc(db, loop_rate_hz=1000.0, sim_frame_s=0.001)
    late.write_text(
        text.replace('BA_ "GenMsgStartDelayTime" BO_ 24 7;', 'BA_ "GenMsgStartDelayTime" BO_ 24 12;')
    )
    db = cantools.database.load_file(str(late), database_format="dbc", strict=True)
    with pytest.raises(ConfigError, match=r"RIGCTL_HEARTBEAT: its 12 ms start delay"):
        check_rig_against_dbc(db, loop_rate_hz=1000.0)


def test_the_periodic_frames_are_spread_over_the_cycles() -> None:
    """The phases the DBC gives (bench/README.md, issue 10 session 14): of the 10 ms messages only the drive's
    status and command share a millisecond (their timing is the drive's control, left as it was), and no two
    node heartbeats fall in one millisecond of their 100 ms."""
    from rigctl.can.dbc import start_delay_s

    def phase_ms(name: str, period_ms: int) -> int:
        m = DB.get_message_by_name(name)
        return round(start_delay_s(m) * 1000.0) % period_ms

    ten = {n: phase_ms(n, 10) for n in ("SAFETY_ESTOP", "RIGCTL_HEARTBEAT", "DRIVE_STATUS", "DRIVE_CMD")}
    assert len(set(ten.values())) == 3 and ten["DRIVE_STATUS"] == ten["DRIVE_CMD"]
    hb = [m.name for m in DB.messages if m.name.startswith("HB_")]
    assert len({phase_ms(n, 100) for n in hb}) == len(hb) == 7
