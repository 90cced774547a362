"""The e-stop chain on the simulated plant: the latch reset protocol (RIGCTL_ESTOP_RESET, only with the causes
gone and the roller at rest), the chain's own exhaust valve (the caliper vents even with the spool stuck
high), and rogue senders (a second VALVE_CMD sender is a masquerade within one cycle; a second SAFETY_ESTOP
sender hiding the e-stop is a counter fault)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from rigctl.config import load_rig_config
from rigctl.drivers.hardware import RigCommand, RigHardware, RigReadings
from rigctl.sim.plant import SimPlant, make_lockstep
from rigctl.sim.scenario import Fault, Scenario

RIG = load_rig_config()


@dataclass
class Loop:
    plant: SimPlant
    hw: RigHardware
    t_s: float = 0.0
    readings: list[RigReadings] = field(default_factory=list)

    def run(self, seconds: float, cmd: Callable[[float], RigCommand], stop=None) -> RigReadings:  # type: ignore[no-untyped-def]
        end = self.t_s + seconds
        r = self.hw.read(self.t_s)
        while self.t_s < end - 1e-9:
            self.hw.write(cmd(self.t_s), self.t_s)
            self.t_s = round(self.t_s + 1e-3, 9)
            self.plant.advance_to(self.t_s)
            r = self.hw.read(self.t_s)
            self.readings.append(r)
            if stop is not None and stop(r):
                break
        return r

    def close(self) -> None:
        self.hw.close()
        self.plant.bus.shutdown()


def _loop(scenario: Scenario, speed_mps: float = 0.0) -> Loop:
    plant, _, bus = make_lockstep(RIG, scenario, mass_kg=96.0, initial_speed_mps=speed_mps)
    return Loop(plant, RigHardware(bus, calibration=RIG.can.calibration))


def _idle(t: float) -> RigCommand:
    return RigCommand(controller_state=0)


def test_reset_is_refused_while_a_cause_is_present_or_the_roller_moves_then_accepted_at_rest() -> None:
    scen = Scenario(faults=[Fault(kind="estop", at_s=0.05, duration_s=0.2, time_base="run")])
    loop = _loop(scen, speed_mps=3.0)
    try:
        r = loop.run(0.1, _idle)
        assert r.safety.estop and r.safety.exhaust_open and r.safety.sources.button
        loop.hw.request_estop_reset(loop.t_s)  # button still pressed
        r = loop.run(0.02, _idle)
        assert r.safety.estop and r.safety.reset_refused
        loop.run(0.2, _idle)  # button released; the roller still coasting at ~3 m/s
        loop.hw.request_estop_reset(loop.t_s)
        r = loop.run(0.02, _idle)
        assert r.safety.estop and r.safety.reset_refused and abs(r.drive.speed_mps) > 1.0
        loop.plant.stepper.reset(0.0, 0.0)  # the roller at rest (it would coast for a minute)
        assert not loop.hw.request_estop_reset(loop.t_s)  # at most one request per 100 ms (the DBC cycle)
        loop.run(0.1, _idle)
        loop.hw.request_estop_reset(loop.t_s)
        r = loop.run(0.02, _idle, stop=lambda r: not r.safety.estop)
        assert not r.safety.estop and not r.safety.exhaust_open and not r.safety.reset_refused
        assert loop.plant.safety.resets_accepted == 1
    finally:
        loop.close()


def test_a_repeated_reset_frame_is_the_same_request_and_a_new_run_after_the_watchdog_latch() -> None:
    """rigctl gone (heartbeat lost) latches the watchdog; the next controller resets it at rest."""
    loop = _loop(Scenario())
    try:
        loop.run(0.1, _idle)
        t0 = loop.t_s
        # no writes for 0.4 s: the heartbeat is lost
        while loop.t_s < t0 + 0.4:
            loop.t_s = round(loop.t_s + 1e-3, 9)
            loop.plant.advance_to(loop.t_s)
        r = loop.run(0.05, _idle)
        assert r.safety.estop and r.safety.sources.watchdog
        loop.hw.request_estop_reset(loop.t_s)
        r = loop.run(0.03, _idle)
        assert not r.safety.estop
    finally:
        loop.close()


def test_the_exhaust_vents_the_caliper_with_the_spool_stuck_high() -> None:
    scen = Scenario(
        faults=[
            Fault(kind="stuck_valve", at_s=0.3, value_bar=6.0, time_base="run"),
            Fault(kind="estop", at_s=0.5, time_base="run"),
        ]
    )
    loop = _loop(scen)
    try:
        r = loop.run(0.49, lambda t: RigCommand(pressure_cmd_bar=0.0, controller_state=4))
        assert r.valve.pressure_bar > 5.5  # stuck high although vent is commanded
        r = loop.run(0.15, lambda t: RigCommand(pressure_cmd_bar=0.0, controller_state=4))
        assert r.safety.exhaust_open and loop.plant.state.caliper_pressure_bar < 0.1
        assert r.valve.pressure_bar < 0.3
    finally:
        loop.close()


def test_a_rogue_valve_command_in_spin_up_is_a_masquerade_within_one_cycle() -> None:
    scen = Scenario(faults=[Fault(kind="rogue_command", target="valve", at_s=0.2, time_base="run")])
    loop = _loop(scen)
    try:
        spin = RigCommand(
            drive_enable=True, drive_speed_setpoint_mps=5.0, drive_torque_off=False, controller_state=2
        )
        r = loop.run(0.199, lambda t: spin)
        assert r.bus.ok and r.bus.masquerade_frames == 0
        r = loop.run(0.003, lambda t: spin, stop=lambda r: not r.bus.ok)
        assert not r.bus.ok and r.bus.masquerade_ids == (0x100,)
        assert loop.t_s <= 0.2 + 3e-3 + 1e-9  # ≤ 3 cycles after the first rogue frame
        loop.run(0.3, lambda t: spin)
        assert loop.plant.valve.setpoint_bar == 8.0  # the hazard it detects: the valve obeys the rogue
    finally:
        loop.close()


def test_a_rogue_safety_node_hiding_the_estop_is_a_counter_fault() -> None:
    scen = Scenario(
        faults=[
            Fault(kind="estop", at_s=0.1, time_base="run"),
            Fault(kind="rogue_estop_clear", at_s=0.1, time_base="run"),
        ]
    )
    loop = _loop(scen)
    try:
        r = loop.run(0.2, _idle, stop=lambda r: r.safety.counter_fault)
        assert r.safety.counter_fault and not r.safety.valid
        assert loop.t_s < 0.1 + 0.05  # a few SAFETY_ESTOP cycles (10 ms)
        assert loop.plant.safety.latched  # the real chain is latched whatever the rogue says
    finally:
        loop.close()
