"""One manoeuvre end to end: open the backend, run the loop, log everything, return the summary.

This is the manager of the ros2_control picture: it picks the hardware (the rig's bus, or the simulated
plant on an in-process bus), the clock (lockstep or realtime), the controller, and the run log, then hands
them to :class:`~rigctl.control.loop.ControlLoop`. ``rigctl run`` and the anti-skid bench both call
:func:`run_manoeuvre`.
"""

from __future__ import annotations

import contextlib
import gc
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from rigctl.analysis.metrics import STOP_SPEED_MPS, compute_summary
from rigctl.antiskid import get_controller
from rigctl.antiskid.base import AntiskidController
from rigctl.antiskid.external import ExternalEcu
from rigctl.base.clock import Clock
from rigctl.base.errors import ConfigError
from rigctl.base.outcome import EXIT_ABORTED, EXIT_FAULT, EXIT_LOG_ERROR, EXIT_OK
from rigctl.config import RigConfig, wall_clock_tolerances
from rigctl.control.backend import open_backend
from rigctl.control.loop import ControlLoop, LoopResult
from rigctl.control.manoeuvre import Manoeuvre
from rigctl.control.phases import Phase
from rigctl.model.similitude import axle_load_t_to_rig_kg, kmh_to_rig_mps
from rigctl.sim.scenario import Scenario

Backend = Literal["sim", "can"]
ClockKind = Literal["lockstep", "realtime"]


@dataclass
class RunOptions:
    backend: Backend = "sim"
    interface: str | None = None
    channel: str | None = None
    scenario: Scenario | None = None
    scenario_path: Path | None = None
    clock: ClockKind = "realtime"
    log_dir: Path | None = None
    """Where the MCAP goes; None = no log file."""
    rerun: str = "off"
    seed: int | None = None
    controller: str | None = None
    """Override the manoeuvre's anti-skid controller (the bench uses it); "none" disables it."""
    safe_max_s: float = 180.0
    """After a trip, hold the safe state until rest is confirmed by two sources, at most this long."""
    on_cycle: Callable[[ControlLoop], None] | None = None
    """Called from the loop thread after each cycle (cheap: the console only reads a snapshot)."""
    on_backend: Callable[[Any], None] | None = None
    """Called with the opened :class:`~rigctl.control.backend.Backend` before the loop starts: the fault
    campaign reads the simulated plant's ground truth through it (``backend.plant``)."""
    extra_metadata: dict[str, Any] = field(default_factory=dict)
    plant: Any | None = None
    """An existing lockstep simulated plant to run on (it is not restarted or shut down by this run)."""
    truth_rate_hz: float | None = None
    """``/sim/truth`` records per simulated second (every plant frame if None or above the plant's rate)."""


@dataclass
class RunResult:
    summary: dict[str, Any]
    exit_code: int
    loop: LoopResult
    log_path: Path | None
    plant_end: dict[str, float] | None = None
    """The simulated plant's ground truth when rigctl let go (sim backend only): what the safety case
    judges (roller speed at let-go), never what the loop saw."""


def _controller_for(m: Manoeuvre, opts: RunOptions) -> AntiskidController | None:
    name = opts.controller
    if name is None:
        if not m.antiskid.enabled:
            # a misspelt name (or bad parameters) is an error even when switched off
            get_controller(m.antiskid.controller, m.antiskid.params, source="manoeuvre: antiskid")
            return None
        name = m.antiskid.controller
    if name == "none":
        return None
    # the manoeuvre's parameters belong to the manoeuvre's controller (an override by name brings its own)
    params = m.antiskid.params if name == m.antiskid.controller else None
    return get_controller(name, params, source="manoeuvre: antiskid")


def _check_limits(m: Manoeuvre, rig: RigConfig) -> None:
    """The rig's design limits, as configured (never above 400 km/h, 25 t): an interlock at set-up time."""
    s = rig.safety
    if m.v0_kmh > s.max_speed_kmh:
        raise ConfigError(
            f"manoeuvre: v0_kmh: {m.v0_kmh:g} exceeds the rig limit safety.max_speed_kmh = {s.max_speed_kmh:g}"
        )
    if m.axle_load_t > s.max_axle_load_t:
        raise ConfigError(
            f"manoeuvre: axle_load_t: {m.axle_load_t:g} exceeds the rig limit safety.max_axle_load_t = {s.max_axle_load_t:g}"
        )


def _plain(obj: Any) -> Any:
    if hasattr(obj, "model_dump"):
        return obj.model_dump(mode="json")
    return obj


def run_manoeuvre(m: Manoeuvre, rig: RigConfig, opts: RunOptions | None = None) -> RunResult:
    """Run ``m`` on the backend ``opts`` names; never raises for what happens on the rig (faults end in the
    safe state and a non-zero exit code), only for invalid input (ConfigError) or a bus that cannot open."""
    opts = opts or RunOptions()
    _check_limits(m, rig)
    v0_mps = kmh_to_rig_mps(m.v0_kmh)
    mass_kg = axle_load_t_to_rig_kg(m.axle_load_t)
    controller = _controller_for(m, opts)
    scenario = opts.scenario
    if opts.backend == "sim" and scenario is None:
        from rigctl.base.paths import sim_dir
        from rigctl.sim.scenario import load_scenario

        scenario = load_scenario(sim_dir() / "scenarios" / "dry.yaml")

    start_wall_ns = time.time_ns()
    log = None
    log_path: Path | None = None
    if opts.log_dir is not None:
        from rigctl.runlog.writer import RunLog, default_log_path

        log_path = default_log_path(Path(opts.log_dir), m.name, start_wall_ns)
        rerun_spec = None
        if opts.rerun and opts.rerun != "off":
            from rigctl.runlog.live import parse_rerun_spec

            rerun_spec = parse_rerun_spec(opts.rerun)
        # The encoding runs in a writer process (off this process's GIL). Lockstep has no deadline to protect:
        # batches go to it from the loop's thread (no GIL hand-overs); realtime feeds it from a thread so that
        # no cycle waits for a pipe. A live Rerun view needs the encoder here: then a writer thread.
        log = RunLog(
            log_path,
            rerun=rerun_spec,
            threaded=opts.clock != "lockstep" or opts.backend != "sim",
            process=True,
        )

    clock_ref: list[Clock] = []

    def _now_ns() -> int:
        c = clock_ref[0]
        return c.wall_ns(c.now_s())

    try:
        backend = open_backend(
            rig,
            kind=opts.backend,
            clock=opts.clock,
            scenario=scenario,
            mass_kg=mass_kg,
            seed=opts.seed,
            interface=opts.interface,
            channel=opts.channel,
            on_frame=log.cycle_frame if log is not None else None,  # stamped with the cycle's time
            start_wall_ns=start_wall_ns,
            plant=opts.plant,
        )
    except BaseException:
        if log is not None:  # nothing ran: leave no empty log behind (the error says what went wrong)
            log.close()
            if log_path is not None:
                with contextlib.suppress(OSError):
                    log_path.unlink()
        raise
    clock = backend.clock
    clock_ref.append(clock)
    hw = backend.hw
    if backend.plant is not None and log is not None:
        backend.plant.truth_every = _truth_every(rig, opts.truth_rate_hz)
        if backend.owns_plant:
            # /sim/truth from the plant of this run (a reused plant's truth is its owner's); set before the
            # plant runs its first frame (lockstep: the loop's first wait; realtime: backend.start())
            backend.plant.truth_row_sink = _make_truth_row_sink(log, clock)
    if isinstance(controller, ExternalEcu):  # the WSP ECU on the bus: its port needs the open bus and clock
        from rigctl.control.ecu import BusEcuPort

        controller.attach(BusEcuPort(hw, clock))
    try:
        if opts.on_backend is not None:
            opts.on_backend(backend)
        if log is not None:
            from rigctl.runlog.writer import versions_metadata

            log.capture_logging(_now_ns)  # python-can's (and every library's) warnings into /events

            log.metadata("versions", versions_metadata())
            log.metadata(
                "manoeuvre",
                {k: v if isinstance(v, str) else _json(v) for k, v in m.model_dump(mode="json").items()},
            )
            log.metadata("rig_config", {"json": _json(rig.model_dump(mode="json"))})
            log.metadata(
                "scenario",
                {"json": _json(_plain(scenario)) if scenario else "", "path": str(opts.scenario_path or "")},
            )
            log.metadata("calibration", {"json": _json(_plain(hw.calibration))})
            log.metadata(
                "run",
                {
                    "backend": opts.backend,
                    "clock": opts.clock,
                    "seed": str(opts.seed),
                    "controller": controller.name if controller else "none",
                    "v0_mps": repr(v0_mps),
                    "mass_kg": repr(mass_kg),
                    "start_wall_ns": str(start_wall_ns),
                    **{k: str(v) for k, v in opts.extra_metadata.items()},
                },
            )

        loop = ControlLoop(
            rig,
            m,
            hw,
            clock,
            v0_mps=v0_mps,
            mass_kg=mass_kg,
            controller=controller,
            stop_speed_mps=STOP_SPEED_MPS,
            on_row=log.state_row if log else None,
            on_control=log.control if log else None,
            on_event=(lambda ns, lvl, text: log.event(ns, lvl, text)) if log else None,
            safe_max_s=opts.safe_max_s,
            overrun_trip_s=wall_clock_tolerances(rig, simulated_plant=opts.backend == "sim")[1],
        )
        runner_state["loop"] = loop
        if log is not None:
            from rigctl.control.loop import STATE_FIELDS

            log.state_fields(STATE_FIELDS)
        switch_interval_s = sys.getswitchinterval()
        if not clock.lockstep:
            _realtime_setup(rig)
        backend.start()
        loop.on_cycle = _watch_log(log, loop, opts.on_cycle) if log is not None else opts.on_cycle
        # The cyclic garbage collector's full passes stop every thread for tens of ms once a run has built up
        # its objects; the loop makes no reference cycles, so freeze what exists and collect after the run.
        gc_was_enabled = gc.isenabled()
        gc.collect(1)  # the young generations only: a full pass here costs ~30 ms CPU before the first cycle
        gc.freeze()
        gc.disable()
        try:
            res = loop.run()
        except KeyboardInterrupt:
            loop.request_abort("operator abort (Ctrl-C)")
            res = loop.run(max_cycles=1)
        finally:
            gc.unfreeze()
            if gc_was_enabled:
                gc.enable()
            sys.setswitchinterval(switch_interval_s)  # the process's own setting again after the run
        # After the run: keep the rig safe — torque off, and vent only once stopped.
        loop.deactivate()
        plant_end = _plant_end(backend.plant)
    except BaseException as exc:
        # A bug must not lose the log: record it and finish the file before the error propagates.
        if log is not None:
            log.event(clock.wall_ns(clock.now_s()), "fatal", f"rigctl crashed: {exc!r}")
            log.close(raise_on_error=False)
        raise
    finally:
        backend.close()
        runner_state.pop("loop", None)

    summary = make_summary(res, loop, m, opts, v0_mps, mass_kg, log_path, controller)
    summary["log_error"] = None
    if log is not None:
        summary["log_error"] = log.error
        log.summary(summary)
        log.close(raise_on_error=False)  # a log that failed must not cost the operator the summary
        _note_log_error(summary, log.error)
    return RunResult(
        summary=summary, exit_code=int(summary["exit_code"]), loop=res, log_path=log_path, plant_end=plant_end
    )


def _plant_end(plant: Any) -> dict[str, float] | None:
    if plant is None:
        return None
    truth = plant.truth
    return {
        "t_s": float(truth.t_s),
        "roller_speed_mps": float(truth.roller_speed_mps),
        "wheel_speed_mps": float(truth.wheel_speed_mps),
        "pressure_bar": float(truth.caliper_pressure_bar),
    }


def _note_log_error(summary: dict[str, Any], error: str | None) -> None:
    """``log_error`` in the summary; a run that was otherwise ``ok`` exits ``EXIT_LOG_ERROR`` (a fault or an
    abort keeps its own, more urgent code)."""
    summary["log_error"] = error
    if error is not None and summary["exit_code"] == EXIT_OK:
        summary["exit_code"] = EXIT_LOG_ERROR


def _watch_log(
    log: Any, loop: ControlLoop, on_cycle: Callable[[ControlLoop], None] | None
) -> Callable[[ControlLoop], None]:
    """The loop's per-cycle hook plus one look at the log: a write error becomes one warning event (the console
    shows it) while control goes on."""
    reported = False

    def hook(lp: ControlLoop) -> None:
        nonlocal reported
        if not reported and log.error is not None:
            reported = True
            t_s = lp.clock.now_s()
            lp._event(t_s, "warning", f"run log: writing failed ({log.error}); control goes on, not logged")
        if on_cycle is not None:
            on_cycle(lp)

    return hook


def _truth_every(rig: RigConfig, rate_hz: float | None) -> int:
    """Plant frames per ``/sim/truth`` record for ``rate_hz`` (1: every frame)."""
    frame_s = rig.sim.frame_s
    if rate_hz is None or rate_hz * frame_s >= 1.0:
        return 1
    return max(1, round(1.0 / (rate_hz * frame_s)))


def _make_truth_row_sink(log: Any, clock: Clock) -> Callable[[float, tuple[Any, ...]], None]:
    """The plant's ``truth_row_sink`` (called at ``opts.truth_rate_hz``: ``SimPlant.truth_every``).

    Lean: the fields are declared once (``rigctl.sim.plant.TRUTH_ROW_FIELDS``: the plant's ``PlantTruth`` fields
    and its numeric extras), each record is a tuple built by the plant without the truth object or the extras
    dict; the dict is built in the writer process. Extras that are None now (``brake_t_s`` before the brake)
    are logged as null; the list of active faults is not logged."""
    from rigctl.sim.plant import TRUTH_ROW_FIELDS

    log.truth_fields(TRUTH_ROW_FIELDS)
    wall_ns = clock.wall_ns
    truth_row = log.truth_row

    def sink(t_s: float, row: tuple[Any, ...]) -> None:
        truth_row(wall_ns(t_s), row)

    return sink


runner_state: dict[str, ControlLoop] = {}
"""The loop of the run in progress (for signal handlers that must reach it)."""


def _json(obj: Any) -> str:
    import json

    return json.dumps(obj, default=str, sort_keys=True)


def _realtime_setup(rig: RigConfig) -> None:
    """Optional OS real-time settings (off by default) and a short GIL switch interval."""
    import os

    sys.setswitchinterval(rig.loop.gil_switch_interval_s)
    rt = rig.loop.realtime
    try:
        if rt.cpu_affinity:
            os.sched_setaffinity(0, set(rt.cpu_affinity))
        if rt.sched_fifo_priority:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(rt.sched_fifo_priority))
        if rt.mlockall:
            import ctypes

            libc = ctypes.CDLL("libc.so.6", use_errno=True)
            if libc.mlockall(3) != 0:  # MCL_CURRENT | MCL_FUTURE
                raise OSError(ctypes.get_errno(), "mlockall failed")
    except (OSError, AttributeError) as exc:
        print(f"rigctl: real-time settings not applied: {exc}", file=sys.stderr)


def _valve_travel(cols: dict[str, np.ndarray]) -> dict[str, float]:
    """Pressure travel Σ|Δp| from brake application to the end of the brake phase: the air-use proxy."""
    phase = cols.get("phase")
    if phase is None or not len(phase):
        return {"valve_travel_bar": 0.0, "pressure_travel_bar": 0.0}
    in_brake = phase == "brake"
    out = {}
    for key, col in (("valve_travel_bar", "pressure_cmd_bar"), ("pressure_travel_bar", "pressure_bar")):
        x = np.asarray(cols[col], dtype=float)[in_brake]
        out[key] = float(np.abs(np.diff(x)).sum()) if x.size > 1 else 0.0
    return out


def make_summary(
    res: LoopResult,
    loop: ControlLoop,
    m: Manoeuvre,
    opts: RunOptions,
    v0_mps: float,
    mass_kg: float,
    log_path: Path | None,
    controller: AntiskidController | None,
) -> dict[str, Any]:
    cols = {k: np.asarray(v) for k, v in res.columns.items()}
    metrics = compute_summary(cols, v0_mps)
    if res.phase is Phase.DONE:
        result, code = "ok", EXIT_OK
    elif loop.aborted:
        result, code = "aborted", EXIT_ABORTED
    else:
        result, code = "fault", EXIT_FAULT
    summary: dict[str, Any] = {
        k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in metrics.items()
    }
    summary.update(_valve_travel(cols))
    summary.update(
        {
            "overruns": int(res.stats["overruns"]),
            "log": str(log_path) if log_path else None,
            "result": result,
            "exit_code": code,
            "cause": res.cause,
            "phase": res.phase.value,
            "manoeuvre": m.name,
            "v0_kmh": m.v0_kmh,
            "axle_load_t": m.axle_load_t,
            "v0_mps": v0_mps,
            "mass_kg": mass_kg,
            "controller": controller.name if controller else "none",
            "backend": opts.backend,
            "clock": opts.clock,
            "trip_t_s": res.trip_t_s,
            "trip": res.trip.as_dict() if res.trip is not None else None,
            "safe_state": res.safe or None,
            "rest_confirmed": res.phase is Phase.DONE or bool(res.safe.get("rest_confirmed")),
            "wheel_lock_limit_s": m.wheel_lock_limit_s,
            "cycles": int(res.stats["cycles"]),
            "loop": {k: v for k, v in res.stats.items()},
            "interlocks": {
                "clamped_high": res.interlocks.clamped_high,
                "vented_low": res.interlocks.vented_low,
                "blocked_by_drive": res.interlocks.blocked_by_drive,
            },
        }
    )
    return summary
