"""CPU cost of the CAN layer per frame and per 1 kHz control cycle (quoted, never asserted).

Figures: decode+validate µs per received frame (RxChannel + the device driver's handle), encode µs per sent
frame (TxChannel via the driver), one RigHardware read+write cycle with the contract's frame mix (on a null
bus, and on the lockstep plant's LeanVirtualBus hot and with the caches evicted between cycles, which is what
a real lockstep run sees), and the raw cantools decode/encode the driver work started from. CPU time is ``time.thread_time`` (not wall time), best of
``--repeat`` runs, so other load on the machine inflates it less.

    python bench/bench_can.py [--frames 20000] [--repeat 5] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable

import can

from rigctl.can.calibration import Calibration
from rigctl.can.dbc import bus_load, load_dbc
from rigctl.drivers.hardware import RigCommand, RigHardware

DB = load_dbc()


def frames_for(name: str, n: int, **extra: float) -> list[can.Message]:
    m = DB.get_message_by_name(name)
    out = []
    for k in range(n):
        sig = {s.name: 0 for s in m.signals} | extra | {"Counter": k % 16}
        if name.endswith("_ENC"):
            sig["Count"] = (k * 700) % (1 << 32)
            sig["TimestampUs"] = (k * 1000) % (1 << 24)
        out.append(can.Message(arbitration_id=m.frame_id, data=m.encode(sig), is_extended_id=False))
    return out


class NullBus(can.BusABC):
    """Frames in from a list, frames out to nowhere: measures rigctl's work, not the transport's."""

    def __init__(self) -> None:
        self.pending: list[can.Message] = []
        self.sent = 0
        super().__init__(channel="null")

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.sent += 1

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return (self.pending.pop() if self.pending else None), False


def best_us(fn: Callable[[], int], repeat: int) -> float:
    """Best-of-``repeat`` CPU µs per unit; ``fn`` returns how many units it did."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.thread_time()
        n = fn()
        best = min(best, (time.thread_time() - t0) / n * 1e6)
    return best


def lockstep_cycle(n: int, repeat: int, *, evict: bool) -> dict[str, float]:
    """read and write separately, CPU µs per cycle (best of ``repeat``), on the lockstep plant's bus
    (``LeanVirtualBus`` pair, single thread: frames arrive by ``send_owned_many``, as the plant sends them;
    rigctl drains with ``recv(0.0)`` and sends with ``send``). ``evict``: sweep 8 MB between cycles, as the plant's
    step does to the caches in a real lockstep run — where read and write cost about this, not the hot
    figure."""
    import numpy as np

    from rigctl.sim.bus import open_virtual_pair

    plant, bus = open_virtual_pair(single_thread=True)
    hw = RigHardware(bus, calibration=Calibration(), dbc=DB)
    cycles = min(n // 2, 3000 if evict else n // 2)
    wheel, force = frames_for("WHEEL_ENC", cycles), frames_for("FORCE_BEAM", cycles)
    roller, valve = frames_for("ROLLER_ENC", cycles), frames_for("VALVE_STATUS", cycles)
    cmd = RigCommand(pressure_cmd_bar=4.0)
    junk = np.ones(1 << 20)
    tt = time.thread_time_ns
    best = {"read": math.inf, "write": math.inf}
    for rep in range(repeat):
        t_read = t_write = 0
        for k in range(cycles):
            t = 10.0 * rep + k * 0.001
            batch = [wheel[k], force[k]] + ([roller[k // 2], valve[k // 2]] if k % 2 == 0 else [])
            plant.send_owned_many(  # a fresh copy each, as the plant builds fresh frames
                [
                    can.Message(
                        arbitration_id=f.arbitration_id, data=f.data, is_extended_id=False, timestamp=t
                    )
                    for f in batch
                ]
            )
            if evict:
                junk.sum()
            t0 = tt()
            hw.read(t)
            t1 = tt()
            hw.write(cmd, t)
            t2 = tt()
            t3 = tt()  # the timer's own cost, subtracted
            t_read += (t1 - t0) - (t3 - t2)
            t_write += (t2 - t1) - (t3 - t2)
            plant.drain_nowait()  # rigctl's commands: the plant would take them
        best["read"] = min(best["read"], t_read / cycles / 1e3)
        best["write"] = min(best["write"], t_write / cycles / 1e3)
    hw.close()
    plant.shutdown()
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=20_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    n = a.frames
    hw = RigHardware(NullBus(), calibration=Calibration(), dbc=DB)
    rx = {
        "WHEEL_ENC": (hw.wheel.handle, frames_for("WHEEL_ENC", n)),
        "FORCE_BEAM": (hw.force.handle, frames_for("FORCE_BEAM", n, RawCounts=12345)),
        "VALVE_STATUS": (hw.valve.handle, frames_for("VALVE_STATUS", n, Pressure=3.2, SupplyOk=1)),
        "DRIVE_STATUS": (hw.drive.handle, frames_for("DRIVE_STATUS", n, Speed=12.4, Torque=3.0)),
        "SAFETY_ESTOP": (hw.safety.handle, frames_for("SAFETY_ESTOP", n)),
    }
    res: dict[str, object] = {}
    decode: dict[str, float] = {}
    for name, (handle, frames) in rx.items():

        def run(
            handle: Callable[[can.Message, float], None] = handle, frames: list[can.Message] = frames
        ) -> int:
            for k, f in enumerate(frames):
                handle(f, k * 0.001)
            return len(frames)

        decode[name] = best_us(run, a.repeat)
    res["decode_validate_us_per_frame"] = decode

    def enc_valve() -> int:
        for k in range(n):
            sp = hw.valve.shape(3.0 + (k % 50) * 0.1, k * 0.001)
            hw.valve.frame(sp, k * 0.001)
        return n

    def enc_drive() -> int:
        for k in range(n):
            hw.drive.frame(True, 12.42, False, k * 0.001)
        return n

    def enc_hb() -> int:
        for k in range(n):
            hw.safety.frame(4, False, 0, k * 0.001)
        return n

    res["encode_us_per_frame"] = {
        "VALVE_CMD (clamp+encode)": best_us(enc_valve, a.repeat),
        "DRIVE_CMD": best_us(enc_drive, a.repeat),
        "RIGCTL_HEARTBEAT": best_us(enc_hb, a.repeat),
    }

    # one control cycle: the mix a 1 kHz loop sees (wheel + force every cycle, roller + valve every other)
    wheel, force = frames_for("WHEEL_ENC", n), frames_for("FORCE_BEAM", n)
    roller, valve = frames_for("ROLLER_ENC", n), frames_for("VALVE_STATUS", n)
    bus = hw.bus
    assert isinstance(bus, NullBus)
    cmd = RigCommand(pressure_cmd_bar=4.0)
    cycles = n // 2

    def cycle() -> int:
        for k in range(cycles):
            t = 1.0 + k * 0.001
            bus.pending = [wheel[k], force[k]] + ([roller[k // 2], valve[k // 2]] if k % 2 == 0 else [])
            hw.read(t)
            hw.write(cmd, t)
        return cycles

    res["cycle_us_read_write"] = best_us(cycle, a.repeat)
    res["frames_per_cycle"] = {"rx": 3.0, "tx": 1.2}
    res["cycle_us_lockstep_bus"] = lockstep_cycle(n, a.repeat, evict=False)
    res["cycle_us_lockstep_bus_cold"] = lockstep_cycle(n, a.repeat, evict=True)

    m = DB.get_message_by_name("WHEEL_ENC")
    data = frames_for("WHEEL_ENC", 1)[0].data
    values = m.decode(data)

    def raw_dec() -> int:
        for _ in range(n):
            m.decode(data, decode_choices=False, scaling=True)
        return n

    def raw_enc() -> int:
        for _ in range(n):
            m.encode(values, scaling=True, strict=False)
        return n

    res["cantools_baseline_us"] = {"decode": best_us(raw_dec, a.repeat), "encode": best_us(raw_enc, a.repeat)}
    res["bus_load_worst_case"] = bus_load(DB).total
    hw.close()
    if a.json:
        print(json.dumps(res, indent=2))
        return
    print("decode + validate, CPU µs per received frame (target < 10):")
    for k, v in decode.items():
        print(f"  {k:<16} {v:6.2f}")
    print("encode, CPU µs per sent frame (target < 10):")
    for k, v in res["encode_us_per_frame"].items():  # type: ignore[attr-defined]
        print(f"  {k:<26} {v:6.2f}")
    print(f"one read+write cycle (3 rx, ~1.2 tx frames + readings): {res['cycle_us_read_write']:.1f} µs CPU")
    for key, what in (("cycle_us_lockstep_bus", "hot"), ("cycle_us_lockstep_bus_cold", "caches evicted")):
        c = res[key]
        print(f"  on the lockstep bus, {what}: read {c['read']:.1f} µs, write {c['write']:.1f} µs")  # type: ignore[index]
    print(
        f"cantools alone: decode {res['cantools_baseline_us']['decode']:.2f} µs, "  # type: ignore[index]
        f"encode {res['cantools_baseline_us']['encode']:.2f} µs"
    )  # type: ignore[index]
    print(f"bus load at the DBC's cycle times, worst-case stuffing: {100 * res['bus_load_worst_case']:.1f} %")  # type: ignore[operator]


if __name__ == "__main__":
    main()
