"""A team's CI test of its anti-skid controller against the simulated plant (the example of docs/testing.md).

Runs in lockstep in the test process: deterministic, no bus, no wall clock. The fixtures come from the
``rigctl.testing`` pytest plugin, which an installed rigctl registers with pytest (entry point ``pytest11``).
"""

from __future__ import annotations

from rigctl.testing import (
    assert_no_wheel_lock,
    assert_run_ok,
    assert_stops_within,
    parametrize_cells,
)

# A manoeuvre as a mapping (a path to a YAML file works the same); speeds and loads are full scale.
MANOEUVRE = {
    "name": "ci-wet-100kmh-12t",
    "v0_kmh": 100,
    "axle_load_t": 12,
    "brake": {"pressure_bar": 8.0, "ramp_s": 1.0},
    "antiskid": {"enabled": True, "controller": "default"},  # or "my_pkg.wsp:MyController", an entry point
}
WET_RAIL = {"friction_law": "fingberg", "mu0": 0.14}  # a scenario (or a path to sim/scenarios/*.yaml)


def test_wet_rail_stop_without_wheel_lock(rigctl_run):
    run = rigctl_run(MANOEUVRE, WET_RAIL, log=True)
    assert_run_ok(run)  # failing: the cause, the trip time, the log and a plot of the run
    assert_no_wheel_lock(run, max_s=0.1)
    assert_stops_within(run, max_distance_m=1.25 * 64.0)  # rig-scale metres; ideal wet stop ≈ 63 m
    brake = run.brake_columns()  # /rig/state over the brake phase, numpy arrays
    assert brake["pressure_cmd_bar"].max() <= 8.0
    moving = brake["roller_speed_mps"] > 0.5
    assert (brake["wheel_speed_mps"][moving] > 0.9 * brake["roller_speed_mps"][moving]).mean() > 0.99
    controller_topic = run.log().control[run.summary["controller"]]  # everything else the log holds
    assert len(controller_topic["command_bar"]) == len(brake["t_s"])


def test_the_controller_releases_when_adhesion_drops(rigctl_run):
    drop = {**WET_RAIL, "mu0": 0.4, "adhesion": [{"from_m": 8.0, "mu0": 0.07}]}
    run = rigctl_run(MANOEUVRE, drop, seed=1)
    assert_run_ok(run)
    brake = run.brake_columns()
    after_drop = brake["distance_m"] > 8.0
    assert brake["pressure_cmd_bar"][after_drop].min() < brake["pressure_cmd_bar"][~after_drop].max()


@parametrize_cells(select="mu0.07 50km/h*", controllers=["default"])
def test_bench_cell_on_the_full_stack(cell, controller, rigctl_cell, rigctl_assert_cell):
    # failing: "bench cell 'mu0.07 50km/h 12t' × controller 'default' misses the acceptance: ratio … lock …
    # plot: …png"
    rigctl_assert_cell(rigctl_cell(cell, controller, plant="stack"))


@parametrize_cells(quick=True, select=["drop*", "patch*"], controllers=["default"])
def test_bench_cells_on_the_fast_harness(cell, controller, rigctl_cell, rigctl_assert_cell):
    # the fast harness (no bus, no phases) screens; the full stack is the acceptance: a looser ratio here
    rigctl_assert_cell(rigctl_cell(cell, controller, plant="model"), ratio_limit=1.15, lock_limit_s=0.1)
