"""A synthetic braking run with known answers, for the run-log tests, the bench and the crash test.

Why in the package: the SIGKILL test runs it in a child process (``python -m rigctl.runlog.synthetic``), and
the bench uses the same records. Kinematics only, no plant model: the roller decelerates at a constant rate
from brake application, the wheel follows at a small creepage except in an optional lock window where it
stands still and slides on the roller; adhesion there follows a friction law, so every metric and the
identified law are known in closed form.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import can

from rigctl.runlog.reader import STANDARD_GRAVITY_MPS2
from rigctl.runlog.writer import RunLog

PHASE_BRAKE = "brake"


@dataclass(frozen=True, slots=True)
class SyntheticRun:
    v0_mps: float = 10.0
    decel_mps2: float = 2.0
    coast_s: float = 0.3
    after_stop_s: float = 0.2
    dt_s: float = 1e-3
    creepage: float = 0.002
    lock_from_s: float | None = None
    """Brake-relative time at which the wheel locks (None: it never does)."""
    lock_to_s: float | None = None
    mu0: float = 0.3
    law: str = "constant"
    velocity_scale_mps: float | None = None
    normal_force_n: float = 941.0
    """Total on the wheelset (both wheels)."""
    stop_speed_mps: float = 0.05

    def brake_to_stop_s(self) -> float:
        """Exact time from brake application to the roller crossing ``stop_speed_mps``."""
        return (self.v0_mps - self.stop_speed_mps) / self.decel_mps2

    def brake_to_stop_m(self) -> float:
        t = self.brake_to_stop_s()
        return self.v0_mps * t - 0.5 * self.decel_mps2 * t * t

    def mu(self, v_slide_mps: float) -> float:
        from rigctl.model.friction import make_law

        return make_law(self.law, self.mu0, self.velocity_scale_mps).mu_scalar(v_slide_mps)

    def cycles(self) -> Iterator[tuple[dict[str, float | str | bool], dict[str, float | bool]]]:
        """(state record, truth record) per control cycle."""
        t_end = self.coast_s + self.v0_mps / self.decel_mps2 + self.after_stop_s
        n = round(t_end / self.dt_s) + 1
        stopped = False
        for i in range(n):
            t = i * self.dt_s
            tb = t - self.coast_s
            braking = tb >= 0.0
            v = self.v0_mps - self.decel_mps2 * tb if braking else self.v0_mps
            v = max(v, 0.0)
            stopped = stopped or (braking and v < self.stop_speed_mps)
            locked = (
                braking
                and self.lock_from_s is not None
                and self.lock_to_s is not None
                and self.lock_from_s <= tb < self.lock_to_s
            )
            creep = 1.0 if locked else (self.creepage if braking and v > 0 else 0.0)
            wheel = v * (1.0 - creep)
            slide = creep * v
            mu_peak = self.mu(0.0)
            mu_now = self.mu(slide) if locked else mu_peak * 0.8 if braking and v > 0 else 0.0
            force = mu_now * self.normal_force_n
            dist = (self.v0_mps * tb - 0.5 * self.decel_mps2 * tb * tb) if braking else 0.0
            if braking and v == 0.0:
                dist = self.v0_mps**2 / (2 * self.decel_mps2)
            phase = "coast" if not braking else ("release" if stopped else PHASE_BRAKE)
            state: dict[str, float | str | bool] = {
                "t_s": t,
                "phase": phase,
                "roller_speed_mps": v,
                "wheel_speed_mps": wheel,
                "creepage": creep,
                "distance_m": dist,
                "brake_force_n": 2.5 * force if braking else 0.0,
                "pressure_cmd_bar": 4.0 if braking and not stopped else 0.0,
                "pressure_bar": 3.9 if braking and not stopped else 0.0,
                "antiskid_active": bool(locked),
                "adhesion_force_n": force,
                "slide_velocity_mps": slide,
            }
            truth: dict[str, float | bool] = {
                "t_s": t,
                "creepage": creep,
                "slide_velocity_mps": slide,
                "mu": mu_now,
                "mu_peak": mu_peak,
                "creep_force_n": force / 2,  # the plant's truth is per wheel
                "adhesion_limit_n": mu_peak * self.normal_force_n / 2,
                "normal_force_n": self.normal_force_n / 2,
                "sliding": bool(locked),
            }
            yield state, truth


def cycle_frames(i: int, t_s: float) -> list[tuple[can.Message, str]]:
    """Six frames of one cycle (two tx, four rx) with deterministic payloads."""
    out = []
    for k in range(6):
        data = bytes(((i + k * 37 + j) & 0xFF) for j in range(8))
        msg = can.Message(arbitration_id=0x100 + k, data=data, timestamp=t_s, is_extended_id=False)
        out.append((msg, "tx" if k < 2 else "rx"))
    return out


def write_log(
    path: Path,
    spec: SyntheticRun,
    start_wall_ns: int,
    *,
    summary: dict[str, object] | None = None,
    frames: bool = True,
    threaded: bool = True,
    process: bool = False,
) -> int:
    """Write a whole synthetic run to ``path``; return the number of cycles."""
    n = 0
    with RunLog(path, threaded=threaded, process=process) as log:
        log.metadata("manoeuvre", {"name": "synthetic"})
        log.metadata("run", {"v0_mps": spec.v0_mps, "mass_kg": spec.normal_force_n / STANDARD_GRAVITY_MPS2})
        log.event(start_wall_ns, "info", "synthetic run start")
        for i, (state, truth) in enumerate(spec.cycles()):
            t_ns = start_wall_ns + round(float(state["t_s"]) * 1e9)
            log.state(t_ns, state)
            log.truth(t_ns, truth)
            log.control(t_ns, "synthetic", {"creepage": float(state["creepage"])})
            if frames:
                for msg, direction in cycle_frames(i, float(state["t_s"])):
                    log.frame(t_ns, msg, direction)
            n += 1
        if summary is not None:
            log.summary(summary)
    return n


def _paced_forever(path: Path, process: bool = False) -> None:
    """Crash-test child: log at 1 kHz paced to the wall clock until killed, reporting what is on disk."""
    spec = SyntheticRun(v0_mps=1e6, decel_mps2=1.0)  # never stops
    log = RunLog(path, flush_s=0.2, process=process)
    start = time.monotonic()
    start_wall = time.time_ns()
    last_report = -1
    for i, (state, truth) in enumerate(spec.cycles()):
        deadline = start + i * 1e-3
        while (remaining := deadline - time.monotonic()) > 0:
            time.sleep(min(remaining, 1e-3))
        t_ns = start_wall + i * 1_000_000
        log.state(t_ns, state)
        log.truth(t_ns, truth)
        for msg, direction in cycle_frames(i, float(state["t_s"])):
            log.frame(t_ns, msg, direction)
        flushed = log.states_flushed
        if flushed != last_report:
            print(f"flushed {flushed}", flush=True)
            last_report = flushed
    log.close()  # pragma: no cover - the parent kills us first


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="write a synthetic run log (tests and bench)")
    ap.add_argument("path", type=Path)
    ap.add_argument("--paced-forever", action="store_true", help="log at 1 kHz until killed (crash test)")
    ap.add_argument("--process", action="store_true", help="with a writer process (RunLog(process=True))")
    args = ap.parse_args(argv)
    if args.paced_forever:
        _paced_forever(args.path, process=args.process)
    else:
        write_log(args.path, SyntheticRun(), time.time_ns())
    return 0


if __name__ == "__main__":
    sys.exit(main())
