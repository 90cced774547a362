"""Bench cells on the full stack: the manoeuvre runner in lockstep on the simulated plant (virtual bus).

Each cell becomes a manoeuvre (V0, axle load, 8 bar by the cell's ramp, the controller under test), a
scenario (friction law, μ0, the adhesion changes along the distance) and, for the programme's variants, a rig
config whose ``sim:`` realism differs (valve lag and dead time, sensor noise: the plant changes, the
controller's context keeps the nominal ``plant:`` valve). It is run by
:func:`rigctl.control.runner.run_manoeuvre` exactly as ``rigctl run --clock lockstep`` would, without a log
file. Valve activity comes from the run summary; the bench's other figures (``figures.py``) from the loop's
per-cycle columns over the brake window.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rigctl.analysis.metrics import brake_window
from rigctl.campaign.figures import available_force_n, brake_figures
from rigctl.config import RigConfig, load_rig_config
from rigctl.control.manoeuvre import AntiskidSpec, BrakeLaw, Manoeuvre
from rigctl.control.runner import RunOptions, run_manoeuvre
from rigctl.sim.scenario import AdhesionChange, Scenario

if TYPE_CHECKING:
    from rigctl.campaign.bench import BenchCell


def cell_manoeuvre(
    cell: BenchCell, controller: str, max_brake_s: float = 120.0
) -> tuple[Manoeuvre, Scenario]:
    from rigctl.campaign.bench import controller_spec

    spec, params = controller_spec(cell, controller)
    m = Manoeuvre(
        name="bench",
        v0_kmh=cell.v0_kmh,
        axle_load_t=cell.axle_load_t,
        max_brake_s=max_brake_s,
        brake=BrakeLaw(pressure_bar=8.0, ramp_s=cell.ramp_s),
        antiskid=AntiskidSpec(
            enabled=controller != "none",
            controller=spec if controller != "none" else "default",
            params=params or {},
        ),
        # the bench judges lock time itself (and `none` slides on purpose): the watchdog must not end the cell
        wheel_lock_limit_s=600.0,
    )
    sc = Scenario(
        friction_law=cell.law,
        mu0=cell.mu0,
        adhesion=[AdhesionChange(from_m=a.from_m, to_m=a.to_m, mu0=a.mu0) for a in cell.adhesion],
    )
    return m, sc


def cell_rig(cell: BenchCell, rig: RigConfig) -> RigConfig:
    """The rig config with the cell's realism variant (``realism_rig``)."""
    return realism_rig(rig, cell.valve_lag_factor, cell.valve_dead_time_factor, cell.noise_factor)


def realism_rig(
    rig: RigConfig,
    valve_lag_factor: float = 1.0,
    valve_dead_time_factor: float = 1.0,
    noise_factor: float = 1.0,
) -> RigConfig:
    """The rig config with a realism variant: the simulated valve's lag and dead time and the sensors' noise
    scaled in ``sim:`` (the plant), and the valve's in ``plant:`` too (the rig config describes the valve it
    has, as after ``rigctl calibrate valve``; below)."""
    if valve_lag_factor == 1.0 and valve_dead_time_factor == 1.0 and noise_factor == 1.0:
        return rig
    sim = rig.sim
    nominal = rig.plant.valve
    valve = sim.valve.model_copy(
        update={
            "time_constant_s": (sim.valve.time_constant_s or nominal.time_constant_s) * valve_lag_factor,
            "dead_time_s": (
                sim.valve.dead_time_s if sim.valve.dead_time_s is not None else nominal.dead_time_s
            )
            * valve_dead_time_factor,
            "pressure_noise_bar": sim.valve.pressure_noise_bar * noise_factor,
            # the valve controller's own tracking fault is set for its valve: a slower valve, a longer time
            "tracking_timeout_s": sim.valve.tracking_timeout_s
            * max(1.0, valve_lag_factor, valve_dead_time_factor),
        }
    )
    f = noise_factor
    encoder = sim.encoder.model_copy(
        update={"interpolation_noise_counts": sim.encoder.interpolation_noise_counts * f}
    )
    beam = sim.force_beam.model_copy(update={"noise_n": sim.force_beam.noise_n * f})
    new_sim = sim.model_copy(update={"valve": valve, "encoder": encoder, "force_beam": beam})
    update: dict[str, object] = {"sim": new_sim}
    if f != 1.0:
        # The rig config describes the sensors it has: the watchdog's valve-pressure plausibility allows the
        # pressure sensor's noise (0.1 bar for the nominal 0.01 bar rms) and would trip on a sensor 3x as
        # noisy (a 0.10 bar reading at vent) — rightly, for a sensor that is not what the config says.
        update["safety"] = rig.safety.model_copy(
            update={"valve_noise_bar": rig.safety.valve_noise_bar * max(f, 1.0)}
        )
    if valve_lag_factor != 1.0 or valve_dead_time_factor != 1.0:
        # The rig config describes the valve it has (as after `rigctl calibrate valve`): the loop's valve-
        # tracking watchdog models the configured valve and would trip on a 2x slower one (more than 1 bar
        # off for 0.15 s on an 8-bar step) — rightly, for a valve that is not what the config says. The
        # controller's context then carries these numbers too; it uses them only to shape the 1-bar pulses
        # below 1 bar, whose mean does not depend on them. (The harness keeps the controller on the nominal
        # valve: there the controller is blind to the variant.)
        pv = nominal.model_copy(
            update={
                "time_constant_s": nominal.time_constant_s * valve_lag_factor,
                "dead_time_s": nominal.dead_time_s * valve_dead_time_factor,
            }
        )
        update["plant"] = rig.plant.model_copy(update={"valve": pv})
    return rig.model_copy(update=update)


def run_cell_stack(
    cell: BenchCell,
    controller: str,
    seed: int = 0,
    max_brake_s: float = 120.0,
    log_dir: Path | None = None,
    log_inline: bool = False,
) -> dict[str, Any]:
    """Run one cell on the full stack: the run summary (``s_stop_m``, ``wheel_lock_s``, ``max_creepage``,
    ``valve_travel_bar`` = Σ|Δ command|, ``pressure_travel_bar`` = Σ|Δ measured pressure| over the brake
    phase, ``v0_actual_kmh``, ``s_stop_norm_m``, …), the figures of ``figures.py``, and ``stopped`` (the
    manoeuvre ended normally; a brake phase longer than ``max_brake_s`` ends as a fault, with no stop
    distance). ``log_dir``: write the run's MCAP there (a campaign keeps the logs of failed cells), in this
    thread with ``log_inline`` (``RunOptions.log_inline``)."""
    base = load_rig_config()
    rig = cell_rig(cell, base)
    m, sc = cell_manoeuvre(cell, controller, max_brake_s)
    res = run_manoeuvre(
        m,
        rig,
        RunOptions(
            backend="sim",
            clock="lockstep",
            scenario=sc,
            controller=m.antiskid.controller if controller != "none" else "none",
            seed=seed or cell.seed,
            log_dir=log_dir,
            log_inline=log_inline,
        ),
    )
    s = dict(res.summary)
    s["stopped"] = res.exit_code == 0
    s.update(_figures(cell, base, res.loop.columns))
    return s


def _figures(cell: BenchCell, rig: RigConfig, columns: dict[str, list[Any]]) -> dict[str, float]:
    cols = {k: np.asarray(v) for k, v in columns.items()}
    window = brake_window(cols)
    if window is None:
        return {}
    i0, i_end, _ = window
    sl = slice(i0, i_end + 1)

    def col(name: str) -> np.ndarray:
        return np.asarray(cols[name][sl], dtype=float)

    t = col("t_s")
    demand = col("brake_demand_bar")
    avail = available_force_n(
        cell.case(), rig.plant, t - t[0], col("roller_speed_mps"), col("distance_m"), demand
    )
    return brake_figures(t, col("pressure_bar"), demand, col("adhesion_force_n"), avail)
