"""Simulated plant speed in lockstep: simulated seconds per CPU second for a full manoeuvre, plant + bus alone.

The manoeuvre: the drive spins the roller up from standstill to V0, holds it, torque off, then the valve
ramps to a fixed pressure in 1 s and holds it until the roller stops — the plant's part of a `rigctl run`.
The rigctl side is a minimal sender (pre-encoded heartbeat, valve and drive commands at their DBC cycle times)
that drains every frame the plant sends, so what is measured is the plant, its nodes and the bus.

Also measured: the same with python-can's stock ``VirtualBus`` (deep copy per frame) instead of
``LeanVirtualBus``, the plant's frames alone (no sender, no receiver) for the per-frame budget, and each
plant frame inside a real lockstep ``rigctl run`` (the plant's share of the whole stack).

    python bench/bench_sim.py [--v0-kmh 100] [--axle-load-t 12] [--pressure-bar 3] [--repeat 3]
                              [--stack-manoeuvre paper-100kmh-12t] [--json]

CPU time is ``time.process_time``; quote figures, never assert them (the CI box is shared and loaded).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from typing import Any

import can
from can.interfaces.virtual import VirtualBus

from rigctl.base.clock import LockstepClock
from rigctl.can.dbc import load_dbc
from rigctl.config import load_rig_config
from rigctl.model.friction import make_law
from rigctl.model.plant import PlantInputs
from rigctl.model.similitude import axle_load_t_to_rig_kg, kmh_to_rig_mps
from rigctl.model.stepper import RealtimeStepper
from rigctl.sim.bus import LeanVirtualBus, unique_channel
from rigctl.sim.plant import SimPlant
from rigctl.sim.scenario import load_scenario

SETTLE_S = 0.5


class Sender:
    """What rigctl puts on the bus, pre-encoded (16 counter variants of each frame)."""

    def __init__(self, bus: can.BusABC) -> None:
        db = load_dbc()
        self.bus = bus
        self.frames: dict[str, list[list[bytes]]] = {}
        self.ids = {
            n: db.get_message_by_name(n).frame_id for n in ("RIGCTL_HEARTBEAT", "VALVE_CMD", "DRIVE_CMD")
        }
        hb = db.get_message_by_name("RIGCTL_HEARTBEAT")
        self.hb = [hb.encode({"State": 4, "EstopRequest": 0, "Errors": 0, "Counter": c}) for c in range(16)]
        self._valve = db.get_message_by_name("VALVE_CMD")
        self._drive = db.get_message_by_name("DRIVE_CMD")
        self._cache: dict[tuple[str, float, int], bytes] = {}
        self.k = 0

    def _enc(self, name: str, key: float, values: dict[str, float], c: int) -> bytes:
        ck = (name, key, c)
        data = self._cache.get(ck)
        if data is None:
            msg = self._valve if name == "VALVE_CMD" else self._drive
            data = msg.encode({**values, "Counter": c})
            self._cache[ck] = data
        return data

    def send(self, t_s: float, pressure_bar: float, drive_mps: float | None) -> None:
        k = self.k
        self.k += 1
        c = k % 16
        send = self.bus.send
        if k % 10 == 0:
            send(
                can.Message(
                    timestamp=t_s,
                    arbitration_id=self.ids["RIGCTL_HEARTBEAT"],
                    data=self.hb[(k // 10) % 16],
                    is_extended_id=False,
                    check=False,
                )
            )
            en = drive_mps is not None
            data = self._enc(
                "DRIVE_CMD",
                drive_mps or 0.0,
                {"SpeedSetpoint": drive_mps or 0.0, "Enable": int(en), "TorqueOff": int(not en)},
                (k // 10) % 16,
            )
            send(
                can.Message(
                    timestamp=t_s,
                    arbitration_id=self.ids["DRIVE_CMD"],
                    data=data,
                    is_extended_id=False,
                    check=False,
                )
            )
        p = round(pressure_bar, 3)
        vent = p < 1.0
        data = self._enc("VALVE_CMD", p, {"PressureSetpoint": 0.0 if vent else p, "Vent": int(vent)}, c)
        send(
            can.Message(
                timestamp=t_s,
                arbitration_id=self.ids["VALVE_CMD"],
                data=data,
                is_extended_id=False,
                check=False,
            )
        )


def manoeuvre(bus_cls: type[VirtualBus], v0_mps: float, mass_kg: float, p_bar: float) -> dict[str, Any]:
    rig = load_rig_config()
    channel = unique_channel("bench-sim")
    kw: dict[str, Any] = {"single_thread": True} if bus_cls is LeanVirtualBus else {}
    plant_bus = bus_cls(channel=channel, preserve_timestamps=True, **kw)
    rigctl_bus = bus_cls(channel=channel, preserve_timestamps=True, **kw)
    plant = SimPlant(rig, load_scenario(), plant_bus, mass_kg=mass_kg)
    clock = LockstepClock(plant.advance_to)
    sender = Sender(rigctl_bus)
    frame = plant.frame_s
    recv = rigctl_bus.recv
    phase = "spinup"
    t_phase = 0.0
    received = 0
    t_spun = t_stop = None
    cpu0 = time.process_time()
    k = 0
    while True:
        t = k * frame
        speed = plant.state.roller_speed_mps  # (plant.truth would build the full truth every frame)
        if phase == "spinup" and plant.drive.enabled and abs(speed - v0_mps) < 0.01 * v0_mps:
            phase, t_phase, t_spun = "settle", t, t
        elif phase == "settle" and t - t_phase >= SETTLE_S:
            phase, t_phase = "brake", t
        elif phase == "brake" and speed < rig.plant.counting.stop_speed_mps:
            t_stop = t
            break
        if t > 600.0:
            raise RuntimeError("manoeuvre did not finish")
        drive = v0_mps if phase in ("spinup", "settle") else None
        pressure = p_bar * min(1.0, (t - t_phase) / 1.0) if phase == "brake" else 0.0
        sender.send(t, pressure, drive)
        k += 1
        clock.sleep_until(k * frame)
        while recv(0.0) is not None:
            received += 1
    cpu = time.process_time() - cpu0
    rigctl_bus.shutdown()
    plant_bus.shutdown()
    return {
        "sim_s": t_stop,
        "spinup_s": t_spun,
        "cpu_s": cpu,
        "realtime_factor": t_stop / cpu,
        "cpu_us_per_frame": cpu / k * 1e6,
        "frames_received": received,
        "frames_per_ms": received / k,
    }


def plant_only(seconds: float, mass_kg: float, v0_mps: float) -> float:
    """CPU µs per model frame of the plant publishing onto a bus nobody drains (no sender)."""
    rig = load_rig_config()
    channel = unique_channel("bench-sim")
    plant_bus = LeanVirtualBus(channel=channel, preserve_timestamps=True)
    plant = SimPlant(rig, load_scenario(), plant_bus, mass_kg=mass_kg, initial_speed_mps=v0_mps)
    cpu0 = time.process_time()
    plant.advance_to(seconds)
    cpu = time.process_time() - cpu0
    plant_bus.shutdown()
    return cpu / round(seconds / plant.frame_s) * 1e6


def stepper_only(seconds: float, mass_kg: float, v0_mps: float, p_bar: float) -> float:
    """CPU µs per frame of the model's RealtimeStepper alone, braking at ``p_bar`` (the part not the plant's)."""
    rig = load_rig_config()
    stepper = RealtimeStepper(rig.plant, mass_kg, make_law("fingberg", 0.4), frame_s=rig.sim.frame_s)
    stepper.reset(v0_mps)
    inputs = PlantInputs(pressure_cmd_bar=p_bar)
    n = round(seconds / rig.sim.frame_s)
    cpu0 = time.process_time()
    for _ in range(n):
        stepper.advance(inputs)  # what the plant calls (step() also builds the full truth)
    return (time.process_time() - cpu0) / n * 1e6


def stack_plant_frames(manoeuvre_name: str) -> dict[str, float]:
    """CPU (``time.thread_time_ns``) of each ``SimPlant._frame`` inside a real ``rigctl run`` in lockstep
    (control loop, drivers, CAN, no log): the plant's share of the whole stack, with the caches the control
    cycle leaves behind — about 1.3–1.5× the plant's cost run alone."""
    from rigctl.base.paths import configs_dir
    from rigctl.control.manoeuvre import load_manoeuvre
    from rigctl.control.runner import RunOptions, run_manoeuvre

    samples: list[int] = []
    orig = SimPlant._frame

    def timed(self: SimPlant) -> None:
        c0 = time.thread_time_ns()
        orig(self)
        samples.append(time.thread_time_ns() - c0)

    SimPlant._frame = timed  # type: ignore[method-assign]
    try:
        rig = load_rig_config()
        m = load_manoeuvre(configs_dir() / "manoeuvres" / f"{manoeuvre_name}.yaml")
        cpu0 = time.process_time()
        res = run_manoeuvre(m, rig, RunOptions(clock="lockstep"))
        cpu = time.process_time() - cpu0
    finally:
        SimPlant._frame = orig  # type: ignore[method-assign]
    samples.sort()
    return {
        "mean_us": sum(samples) / len(samples) / 1000.0,
        "p50_us": samples[len(samples) // 2] / 1000.0,
        "stack_factor": res.summary["cycles"] / rig.loop.rate_hz / cpu,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--v0-kmh", type=float, default=100.0)
    ap.add_argument("--axle-load-t", type=float, default=12.0)
    ap.add_argument("--pressure-bar", type=float, default=3.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--stack-manoeuvre", default="paper-100kmh-12t", help="configs/manoeuvres/<name>.yaml")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    v0, mass = kmh_to_rig_mps(args.v0_kmh), axle_load_t_to_rig_kg(args.axle_load_t)
    lean = [manoeuvre(LeanVirtualBus, v0, mass, args.pressure_bar) for _ in range(args.repeat)]
    stock = [manoeuvre(VirtualBus, v0, mass, args.pressure_bar) for _ in range(max(1, args.repeat // 2))]
    only = [plant_only(5.0, mass, v0) for _ in range(args.repeat)]
    model = [stepper_only(3.0, mass, v0, args.pressure_bar) for _ in range(args.repeat)]
    stack = [stack_plant_frames(args.stack_manoeuvre) for _ in range(args.repeat)]
    best = max(lean, key=lambda r: r["realtime_factor"])
    out = {
        "manoeuvre": f"{args.v0_kmh:g} km/h, {args.axle_load_t:g} t ({mass:.0f} kg), {args.pressure_bar:g} bar",
        "sim_s": round(best["sim_s"], 3),
        "spinup_s": round(best["spinup_s"], 3),
        "frames_per_ms": round(best["frames_per_ms"], 2),
        "realtime_factor_best": round(best["realtime_factor"], 1),
        "realtime_factor_median": round(statistics.median(r["realtime_factor"] for r in lean), 1),
        "cpu_us_per_frame_best": round(best["cpu_us_per_frame"], 1),
        "stock_virtualbus_realtime_factor": round(max(r["realtime_factor"] for r in stock), 1),
        "plant_only_cpu_us_per_frame": round(min(only), 1),
        "model_stepper_cpu_us_per_frame": round(min(model), 1),
        "stack_plant_frame_us_mean": round(min(r["mean_us"] for r in stack), 1),
        "stack_plant_frame_us_p50": round(min(r["p50_us"] for r in stack), 1),
        "stack_realtime_factor": round(max(r["stack_factor"] for r in stack), 2),
    }
    if args.json:
        print(json.dumps(out))
    else:
        for key, value in out.items():
            print(f"{key:36s} {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
