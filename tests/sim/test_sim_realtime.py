"""The plant on the wall clock: in a thread on the ``virtual`` bus, and as its own process (``rigctl sim``) on
vcan0 where that exists. No timing asserts: only that the traffic is complete and consistent; no start-up
sleeps: the process test starts once the plant has published everything (``vcan_helpers.wait_for_plant``)."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import can
import pytest
from sim_helpers import DB, RigctlStub
from vcan_helpers import GUARD_S, HAS_VCAN, HOW, sim_process, wallclock_rig_yaml

from rigctl.config import load_rig_config
from rigctl.sim.bus import open_virtual_pair
from rigctl.sim.plant import SimPlant
from rigctl.sim.scenario import load_scenario


def test_realtime_plant_in_a_thread_on_the_virtual_bus() -> None:
    rig = load_rig_config()
    plant_bus, rigctl_bus = open_virtual_pair()
    plant = SimPlant(rig, load_scenario(), plant_bus, mass_kg=96.0, initial_speed_mps=12.42)
    stop = threading.Event()
    thread = threading.Thread(target=plant.run_realtime, args=(stop,), daemon=True)
    stub = RigctlStub(rigctl_bus, pressure_bar=lambda t: 3.0)
    thread.start()
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 0.4:
            stub.send_due(time.monotonic() - t0)
            stub.drain()
            time.sleep(0.001)
    finally:
        stop.set()
        thread.join(timeout=5.0)
        stub.drain()
        rigctl_bus.shutdown()
        plant_bus.shutdown()
    assert not thread.is_alive()
    assert plant.commands_received > 0 and plant.brake_t_s is not None
    # Every node was heard, in frame order per message (counters continuous), with wall-clock stamps.
    ids = {f.frame_id for f in stub.frames}
    assert {m.frame_id for m in DB.messages if not {"RIGCTL", "WSP_ECU"} & set(m.senders)} <= ids
    enc = stub.of("WHEEL_ENC")
    counters = [f.decode()["Counter"] for f in enc]
    assert all((b - a) % 16 == 1 for a, b in itertools.pairwise(counters))
    assert abs(enc[-1].t_s - time.time()) < 60.0
    assert plant.truth.caliper_pressure_bar > 1.0  # the commands reached the valve


@pytest.mark.vcan
@pytest.mark.skipif(not HAS_VCAN, reason=f"no vcan0 interface ({HOW})")
def test_rigctl_sim_as_its_own_process_on_vcan0(tmp_path: Path) -> None:
    # No start-up sleep: the stub starts once the plant has published every one of its messages.
    with sim_process(wallclock_rig_yaml(tmp_path / "rig.yaml")) as proc:
        bus = can.Bus(interface="socketcan", channel="vcan0", ignore_config=True)
        try:
            stub = RigctlStub(bus, pressure_bar=lambda t: 3.0 if t > 0.3 else 0.0)
            t0 = time.monotonic()
            while time.monotonic() - t0 < 1.5:
                stub.send_due(time.monotonic() - t0)
                stub.drain()
                time.sleep(0.001)
        finally:
            bus.shutdown()
            proc.terminate()
        out, err = proc.communicate(timeout=GUARD_S)
    assert proc.returncode == 0, err
    summary = json.loads(out)
    assert summary["commands_received"] > 0 and summary["brake_t_s"] is not None
    ids = {f.frame_id for f in stub.frames}
    assert {m.frame_id for m in DB.messages if not {"RIGCTL", "WSP_ECU"} & set(m.senders)} <= ids


def test_rigctl_sim_cli_on_a_virtual_bus_prints_json_only() -> None:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "rigctl",
            "sim",
            "--interface",
            "virtual",
            "--channel",
            "rigctl-sim-cli-test",
            "--duration",
            "0.3",
            "--scenario",
            "wet",
            "--axle-load-t",
            "16",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["frames_sent"] > 0 and summary["commands_received"] == 0
    assert summary["t_s"] > 0.1


def test_rigctl_sim_rejects_bad_input() -> None:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "rigctl",
            "sim",
            "--interface",
            "virtual",
            "--channel",
            "x",
            "--scenario",
            "no-such-scenario.yaml",
            "--duration",
            "0.1",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2
    assert "no-such-scenario.yaml" in out.stderr
