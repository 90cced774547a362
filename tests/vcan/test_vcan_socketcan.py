"""SocketCAN behaviour on the real kernel stack (vcan), below the control loop: the receive filters rigctl
sets, error frames, a full transmit queue (ENOBUFS), an interface going down, two interfaces.

Each test drives :class:`~rigctl.drivers.hardware.RigHardware` (what the loop reads and writes through) and
judges with the loop's :class:`~rigctl.control.watchdog.Watchdog`, so the causes asserted are the ones a run
would end with. Frames from "other nodes" come from a second raw socket or from can-utils' ``cansend``.
Nothing here depends on timing: the kernel delivers on its own schedule and :func:`_poll_until` waits for
it (a guard, not an assertion).
"""

from __future__ import annotations

import socket
import struct
import subprocess
import time
from collections.abc import Callable, Iterator

import can
import pytest
from vcan_helpers import (
    DB,
    SCRATCH,
    VCAN0,
    ip,
    need_can_utils,
    needs_vcan,
    open_socketcan,
    scratch_iface,
    tc,
)

from rigctl.can.bus import consumed_frame_ids
from rigctl.can.config import BusConfig
from rigctl.control.watchdog import Watchdog, WatchdogParams
from rigctl.drivers.hardware import RigCommand, RigHardware, RigReadings

pytestmark = needs_vcan

SOL_CAN_RAW = 101  # linux/can/raw.h
CAN_RAW_FILTER = 1
CAN_RAW_ERR_FILTER = 2
CAN_EFF_FLAG = 0x80000000
CAN_ERR_MASK = 0x1FFFFFFF


def _hw(channel: str = VCAN0, **cfg: object) -> RigHardware:
    return RigHardware.open(BusConfig(interface="socketcan", channel=channel, **cfg))  # type: ignore[arg-type]


@pytest.fixture
def hw_factory() -> Iterator[Callable[..., RigHardware]]:
    opened: list[RigHardware] = []

    def make(channel: str = VCAN0, **cfg: object) -> RigHardware:
        hw = _hw(channel, **cfg)
        hw.on_frame = lambda msg, direction: seen.setdefault(id(hw), []).append((msg, direction))
        opened.append(hw)
        return hw

    seen: dict[int, list[tuple[can.Message, str]]] = {}
    make.seen = seen  # type: ignore[attr-defined]
    try:
        yield make
    finally:
        for hw in opened:
            hw.close()


def _rx(make: Callable[..., RigHardware], hw: RigHardware) -> list[can.Message]:
    return [m for m, d in make.seen.get(id(hw), []) if d == "rx"]  # type: ignore[attr-defined]


def _poll_until(hw: RigHardware, done: Callable[[], bool], guard_s: float = 10.0) -> None:
    deadline = time.monotonic() + guard_s
    while True:
        hw.poll(time.monotonic())
        if done():
            return
        if time.monotonic() > deadline:
            return  # the caller's assertions say what is missing
        time.sleep(0.005)


def _frame(name: str, counter: int = 1) -> can.Message:
    m = DB.get_message_by_name(name)
    sig = {s.name: 0 for s in m.signals} | {"Counter": counter}
    return can.Message(arbitration_id=m.frame_id, data=m.encode(sig, strict=False), is_extended_id=False)


def _kernel_filters(bus: can.BusABC) -> list[tuple[int, int]]:
    sock: socket.socket = bus.socket  # type: ignore[attr-defined]
    raw = sock.getsockopt(SOL_CAN_RAW, CAN_RAW_FILTER, 8 * 64)
    words = struct.unpack(f"={len(raw) // 4}I", raw)
    return sorted(zip(words[::2], words[1::2], strict=True))


def _watchdog() -> Watchdog:
    return Watchdog(WatchdogParams(overspeed_mps=10.0))


def _cause(wd: Watchdog, r: RigReadings) -> str | None:
    """The watchdog's verdict on ``r`` as the run's ``cause`` text (None: no trip)."""
    trip = wd.always(r, r.t_s)
    return None if trip is None else str(trip)


def _cansend(channel: str, spec: str) -> None:
    out = subprocess.run(["cansend", channel, spec], capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stderr


# ---------------------------------------------------------------------------------------------- filters
def test_kernel_receive_filters_are_the_ones_rigctl_sets(hw_factory: Callable[..., RigHardware]) -> None:
    hw = hw_factory()
    wanted = [(f["can_id"], f["can_mask"]) for f in hw.bus.filters or []]
    assert wanted, "rigctl.can.bus.open_bus sets kernel filters on SocketCAN (can.kernel_filters: true)"
    # in the kernel: one exact 11-bit match per ID (the EFF bit in the mask keeps 29-bit frames out)
    assert _kernel_filters(hw.bus) == sorted((fid, mask | CAN_EFF_FLAG) for fid, mask in wanted)
    assert all(mask == 0x7FF for _, mask in wanted)
    # every ID the contract says rigctl consumes passes them
    assert set(consumed_frame_ids(DB)) <= {fid for fid, _ in wanted}
    # and error frames are not filtered away (the watchdog needs bus-off / error-passive)
    sock: socket.socket = hw.bus.socket  # type: ignore[attr-defined]
    assert struct.unpack("=I", sock.getsockopt(SOL_CAN_RAW, CAN_RAW_ERR_FILTER, 4))[0] == CAN_ERR_MASK


def test_kernel_filters_deliver_the_contract_and_keep_strays_out(
    hw_factory: Callable[..., RigHardware],
) -> None:
    hw = hw_factory()
    filtered = {f["can_id"] for f in hw.bus.filters or []}
    other = open_socketcan(VCAN0)
    try:
        for m in DB.messages:
            other.send(_frame(m.name))
        strays = [
            can.Message(arbitration_id=0x7FF, data=b"\x00", is_extended_id=False),  # not in the contract
            can.Message(arbitration_id=0x200, data=bytes(8), is_extended_id=True),  # 29-bit twin of WHEEL_ENC
            can.Message(arbitration_id=0x12345, data=b"\x01", is_extended_id=True),
        ]
        for msg in strays:
            other.send(msg)
        other.send(can.Message(arbitration_id=0x200, is_remote_frame=True, dlc=8, is_extended_id=False))
        expected = len([m for m in DB.messages if m.frame_id in filtered]) + 1  # + the remote frame
        _poll_until(hw, lambda: len(_rx(hw_factory, hw)) >= expected)
        got = _rx(hw_factory, hw)
    finally:
        other.shutdown()
    ids = [(m.arbitration_id, m.is_extended_id) for m in got]
    assert sorted(ids) == sorted([(fid, False) for fid in filtered] + [(0x200, False)])
    # the kernel let the remote frame on an exact-match ID through; rigctl's routing counts it as unknown
    assert hw.health.unknown_ids >= 1
    assert hw.health.frames_rx == expected


# ----------------------------------------------------------------------------------------- error frames
def test_error_frames_injected_with_cansend_reach_the_watchdog(
    hw_factory: Callable[..., RigHardware],
) -> None:
    need_can_utils()
    hw = hw_factory()
    wd = _watchdog()
    # error-passive: CAN_ERR_CRTL (0x004) with data[1] = CAN_ERR_CRTL_TX_PASSIVE (0x20), counters in 6/7
    _cansend(VCAN0, "20000204#0020000000008000")
    _poll_until(hw, lambda: hw.health.error_frames >= 1)
    r = hw.read(time.monotonic())
    assert r.bus.error_passive and r.bus.error_passive_events == 1 and r.bus.tx_error_count == 128
    assert _cause(wd, r) is None  # error-passive is degraded, not a trip
    # bus-off (CAN_ERR_BUSOFF 0x040): the safe state, with the cause
    _cansend(VCAN0, "20000040#0000000000000000")
    _poll_until(hw, lambda: hw.health.error_frames >= 2)
    r = hw.read(time.monotonic())
    assert r.bus.bus_off and "bus-off" in r.bus.last_error
    assert _cause(wd, r) == "bus fault: bus-off"
    # restarted (CAN_ERR_RESTARTED 0x100): bus-off clears
    _cansend(VCAN0, "20000100#0000000000000000")
    _poll_until(hw, lambda: hw.health.error_frames >= 3)
    assert not hw.health.bus_off and hw.health.restarts == 1 and hw.health.bus_off_events == 1


def test_error_frames_off_in_the_config_keeps_them_in_the_kernel(
    hw_factory: Callable[..., RigHardware],
) -> None:
    hw = hw_factory(error_frames=False)
    sock: socket.socket = hw.bus.socket  # type: ignore[attr-defined]
    assert struct.unpack("=I", sock.getsockopt(SOL_CAN_RAW, CAN_RAW_ERR_FILTER, 4))[0] == 0
    other = open_socketcan(VCAN0)
    try:
        other.send(
            can.Message(arbitration_id=0x040, is_error_frame=True, data=bytes(8), is_extended_id=False)
        )
        other.send(_frame("VALVE_STATUS"))  # a data frame after it: once it is here, the error frame would be
        _poll_until(hw, lambda: hw.health.frames_rx >= 1)
    finally:
        other.shutdown()
    assert hw.health.frames_rx == 1 and hw.health.error_frames == 0 and not hw.health.bus_off


# ------------------------------------------------------------------------------------ full transmit queue
def test_full_transmit_queue_is_enobufs_and_trips_after_three_cycles(
    hw_factory: Callable[..., RigHardware],
) -> None:
    with scratch_iface() as iface:
        # a tiny queue that does not drain: the plug qdisc holds frames, its limit is txqueuelen frames
        ip("link", "set", iface, "txqueuelen", "4")
        out = tc("qdisc", "replace", "dev", iface, "root", "plug")
        assert out.returncode == 0, f"tc qdisc plug: {out.stderr} (sch_plug module; .ci/vcan-vm.sh loads it)"
        hw = hw_factory(iface)
        wd = _watchdog()
        cmd = RigCommand(pressure_cmd_bar=0.0, controller_state=1)
        causes = []
        t = time.monotonic()
        for k in range(8):  # 1 ms cycles: VALVE_CMD each cycle, DRIVE_CMD and the heartbeat on the first
            hw.write(cmd, t + k * 0.001)
            r = hw.read(t + k * 0.001)
            causes.append(_cause(wd, r))
        h = hw.health
        assert h.frames_tx == 4 and h.tx_buffer_full >= 4 and h.tx_errors == 0 and not h.bus_gone
        assert "ENOBUFS" in h.last_error and "No buffer space available" in h.last_error
        tripped = [c for c in causes if c]
        assert tripped and tripped[0].startswith(
            "bus fault: transmit failing (send: transmit queue full (ENOBUFS)"
        )
        # the queue drains and sending works again, the refused frame first (it kept its due time). (Other
        # sockets on this host got the held frames at send time: SocketCAN's local loopback is not queued.)
        listener = open_socketcan(iface)
        try:
            assert tc("qdisc", "change", "dev", iface, "root", "plug", "release_indefinite").returncode == 0
            sent_before = h.frames_tx
            hw.write(cmd, t + 0.008)
            assert h.frames_tx == sent_before + 1
            msg = listener.recv(5.0)
            assert msg is not None and msg.arbitration_id == DB.get_message_by_name("VALVE_CMD").frame_id
        finally:
            listener.shutdown()


# ------------------------------------------------------------------------------------- interface down
def test_interface_going_down_is_bus_gone_on_both_directions(hw_factory: Callable[..., RigHardware]) -> None:
    with scratch_iface() as iface:
        hw = hw_factory(iface)
        wd = _watchdog()
        t = time.monotonic()
        hw.write(RigCommand(), t)
        r = hw.read(t)
        assert _cause(wd, r) is None and r.bus.ok
        ip("link", "set", iface, "down")
        r = hw.read(t + 0.001)
        assert r.bus.bus_gone and not r.bus.ok
        assert "receive: bus gone" in r.bus.last_error and "Network is down" in r.bus.last_error
        cause = _cause(wd, r)
        assert cause is not None and cause.startswith("bus fault: bus gone (") and "Network is down" in cause
        hw.write(RigCommand(), t + 0.002)
        assert hw.health.tx_errors >= 1 and "send: bus gone" in hw.health.last_error


# ---------------------------------------------------------------------------------------- two interfaces
def test_two_interfaces_are_two_buses(hw_factory: Callable[..., RigHardware]) -> None:
    """The rig has one bus (can0; no gateway between buses), so the second interface only has to be a
    separate bus: rigctl on vcan1 hears vcan1's nodes and nothing of vcan0's traffic."""
    with scratch_iface() as iface:
        on0 = hw_factory(VCAN0)
        on1 = hw_factory(iface)
        a, b = open_socketcan(VCAN0), open_socketcan(SCRATCH)
        try:
            a.send(_frame("VALVE_STATUS", 1))
            a.send(_frame("VALVE_STATUS", 2))
            b.send(_frame("FORCE_BEAM", 1))
            _poll_until(on0, lambda: on0.health.frames_rx >= 2)
            _poll_until(on1, lambda: on1.health.frames_rx >= 1)
            # one more frame on each, to be sure nothing crossed over in the meantime
            a.send(_frame("VALVE_STATUS", 3))
            b.send(_frame("FORCE_BEAM", 2))
            _poll_until(on0, lambda: on0.health.frames_rx >= 3)
            _poll_until(on1, lambda: on1.health.frames_rx >= 2)
        finally:
            a.shutdown()
            b.shutdown()
        valve, force = (
            DB.get_message_by_name("VALVE_STATUS").frame_id,
            DB.get_message_by_name("FORCE_BEAM").frame_id,
        )
        assert [m.arbitration_id for m in _rx(hw_factory, on0)] == [valve] * 3
        assert [m.arbitration_id for m in _rx(hw_factory, on1)] == [force] * 2
        assert all(m.channel == iface for m in _rx(hw_factory, on1))
