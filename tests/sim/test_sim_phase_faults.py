"""``time_base: phase`` faults start ``at_s`` after the plant sees rigctl enter their phase on the bus (its
heartbeat's State; coast = SETTLE with the drive commanded torque off), and only on the first entry."""

from __future__ import annotations

import pytest
from sim_helpers import start

from rigctl.base.errors import ConfigError
from rigctl.base.yamlio import validate_data
from rigctl.sim.faults import phase_seen
from rigctl.sim.scenario import Scenario

IDLE, SPINUP, SETTLE, BRAKING, RELEASE = 0, 2, 3, 4, 5


def _scenario(phase: str, at_s: float = 0.05) -> Scenario:
    return Scenario.model_validate(
        {
            "faults": [
                {
                    "at_s": at_s,
                    "kind": "sensor_dropout",
                    "target": "wheel_encoder",
                    "time_base": "phase",
                    "phase": phase,
                    "duration_s": 0.02,
                }
            ]
        }
    )


def test_phase_seen_maps_heartbeat_state_and_coast() -> None:
    assert phase_seen(SPINUP, True) == "spinup"
    assert phase_seen(SETTLE, True) == "settle"
    assert phase_seen(SETTLE, False) == "coast"
    assert phase_seen(BRAKING, False) == "brake"
    assert phase_seen(RELEASE, False) == "release"
    assert phase_seen(0, False) is None and phase_seen(7, False) is None  # IDLE, SAFE: no anchor


@pytest.mark.parametrize(
    ("phase", "state_at", "torque"),
    [
        ("spinup", SPINUP, True),
        ("settle", SETTLE, True),
        ("coast", SETTLE, False),
        ("brake", BRAKING, False),
        ("release", RELEASE, False),
    ],
)
def test_fault_starts_at_s_after_the_phase_is_seen(phase: str, state_at: int, torque: bool) -> None:
    """The stub reports IDLE until 0.2 s, then the phase's state (heartbeat every 10 ms, on k % 10 == 0)."""
    enter_s = 0.2
    run = start(
        _scenario(phase),
        initial_speed_mps=0.0,
        state=IDLE,
        drive=lambda t: (torque and t >= enter_s, 2.0, not (torque and t >= enter_s)),
    )
    try:
        run.run_until(enter_s)
        assert not run.plant.fault_events
        run.stub.state = state_at
        run.run_until(enter_s + 0.2)
    finally:
        run.close()
    starts = [e.t_s for e in run.plant.fault_events if e.action == "start"]
    assert len(starts) == 1
    # seen with the first heartbeat at/after entry (≤ one 10 ms heartbeat cycle + one frame), then at_s
    assert enter_s + 0.05 <= starts[0] <= enter_s + 0.05 + 0.012, starts


def test_other_phases_do_not_trigger_and_first_entry_only() -> None:
    run = start(_scenario("release", at_s=0.0), initial_speed_mps=0.0, state=IDLE)
    try:
        run.stub.state = BRAKING
        run.run_until(0.3)
        assert not run.plant.fault_events  # braking is not release
        run.stub.state = RELEASE
        run.run_until(0.4)
        run.stub.state = BRAKING
        run.run_until(0.5)
        run.stub.state = RELEASE  # entering release again does not re-arm the fault
        run.run_until(0.7)
    finally:
        run.close()
    assert [e.action for e in run.plant.fault_events] == ["start", "end"]


@pytest.mark.parametrize(
    ("fault", "rule"),
    [
        ({"time_base": "phase"}, "time_base phase needs phase"),
        ({"time_base": "brake", "phase": "coast"}, "phase is only valid with time_base: phase"),
        ({"time_base": "phase", "phase": "cruise"}, "phase"),
    ],
)
def test_phase_keys_are_validated(fault: dict[str, object], rule: str) -> None:
    data = {"faults": [{"at_s": 0.1, "kind": "estop", **fault}]}
    with pytest.raises(ConfigError) as err:
        validate_data(Scenario, data, "sc.yaml")
    assert "sc.yaml" in str(err.value) and "faults.0" in str(err.value) and rule in str(err.value)
