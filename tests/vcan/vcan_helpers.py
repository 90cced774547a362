"""Helpers of the tests that run on real SocketCAN (vcan interfaces; ``tests/conftest.py`` puts this folder on
``sys.path``).

* Where the tests run: ``vcan0`` (and ``vcan1``, the scratch bus of the tests that take an interface down or
  fill its queue) exist where ``drivers/setup-vcan0.sh`` made them or inside the User-Mode Linux guest of
  ``.ci/vcan-vm.sh``; elsewhere these tests skip, saying which.
* No fixed sleeps for start-up: a process that starts the simulated plant waits for the plant's own frames on
  the bus (:func:`wait_for_plant` — the plant announces itself by publishing), and a test that acts "during
  spin-up" waits for rigctl's heartbeat to say so (:func:`wait_for_rigctl_state`). The time limits in here are
  guards against a hung process, never timing assertions.
* Guest stalls: a loaded host can take the guest's one CPU away for seconds (39 s and 98 s were seen at load
  15-19), or one guest process (2.7 s of one loop cycle at load 11). No wall-clock tolerance of a
  real-time control loop survives that, nor should it: the loop trips. The multi-process tests therefore
  run under a :class:`StallWatch` (a thread of the test process that measures how late its own short sleeps
  wake) and :func:`unless_stalled` runs such an attempt again, at most ``ATTEMPTS`` times, only when the
  attempt went wrong *and* the machine measurably stood still for longer than the run's tightest wall-clock
  tolerance (``STALL_S``: the watch, or rigctl's own loop statistics, :func:`held_up`); an attempt that goes
  wrong without a stall fails at once, and so does the last one. Every retried attempt is reported (its result and the
  stall) on the test's output. What is checked is unchanged: the accepted attempt must pass every check.
* Wall-clock tolerances: :func:`wallclock_rig_yaml` widens what the rig config lets a loaded machine get
  away with (stale floors, the loop watchdog) and, inside the guest, whose one slow CPU is shared by the
  plant process and the control loop, runs the rig in slow motion (every rate ÷ 10). What the tests check
  is the mechanism — frames, filters, errors, safe state, logs — not this machine's latency.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

import can
import pytest
import yaml

from rigctl.base.paths import dbc_path, default_rig_config
from rigctl.can.dbc import load_dbc

DB = load_dbc()
VCAN0 = "vcan0"
SCRATCH = "vcan1"
IN_GUEST = os.environ.get("VCANVM_GUEST") == "1"
"""Inside the User-Mode Linux guest of .ci/vcan-vm.sh."""
GUARD_S = 240.0 if IN_GUEST else 60.0
"""Upper bound on any wait for a process (a hung process fails the test instead of hanging CI)."""

HOW = (
    "drivers/setup-vcan0.sh creates it where the kernel has vcan; .ci/vcan-vm.sh runs the tests in a "
    "User-Mode Linux guest where it has not"
)


def iface_exists(name: str) -> bool:
    return Path("/sys/class/net", name).exists()


HAS_VCAN = iface_exists(VCAN0)
needs_vcan = [
    pytest.mark.vcan,
    pytest.mark.skipif(not HAS_VCAN, reason=f"no SocketCAN {VCAN0} interface here ({HOW})"),
]
"""``pytestmark = needs_vcan`` (or ``@pytest.mark.usefixtures`` style, one by one): marked vcan, skipped
without vcan0."""

RIG_NODES = frozenset({"RIGCTL", "WHEEL_ENC", "ROLLER_ENC", "FORCE_BEAM", "VALVE", "DRIVE", "SAFETY"})
"""rigctl and the nodes the simulated plant has: the bus of a run without an external anti-skid ECU."""
RUN_MESSAGES = tuple(
    m
    for m in DB.messages
    if set(m.senders) <= RIG_NODES
    and any(set(sig.receivers) & (RIG_NODES - set(m.senders)) for sig in m.signals)
)
"""The contract's messages on the bus of such a run (not those from or only for another node, e.g. WSP_ECU)."""
PLANT_IDS = frozenset(m.frame_id for m in RUN_MESSAGES if "RIGCTL" not in m.senders)
"""Every message a plant node sends (what rigctl sees of the rig)."""
RIGCTL_IDS = frozenset(m.frame_id for m in RUN_MESSAGES if "RIGCTL" in m.senders)
HEARTBEAT_ID = DB.get_message_by_name("RIGCTL_HEARTBEAT").frame_id


def rigctl(*args: str) -> list[str]:
    return [sys.executable, "-m", "rigctl", *args]


def exact_filters(ids: Any) -> list[can.typechecking.CanFilter]:
    return [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in sorted(ids)]


def open_socketcan(channel: str = VCAN0, ids: Any = None, **kw: Any) -> can.BusABC:
    """A raw socket on ``channel``; ``ids``: kernel filters for exactly those IDs (None = everything)."""
    filters = exact_filters(ids) if ids is not None else None
    return can.Bus(interface="socketcan", channel=channel, ignore_config=True, can_filters=filters, **kw)


def _fail_if_exited(proc: subprocess.Popen[str] | None, what: str, waiting_for: str) -> None:
    if proc is not None and proc.poll() is not None:
        out = proc.stdout.read() if proc.stdout else ""
        err = proc.stderr.read() if proc.stderr else ""
        pytest.fail(f"{what} exited (status {proc.returncode}) before {waiting_for}: {out} {err}")


def wait_for_plant(
    channel: str = VCAN0, proc: subprocess.Popen[str] | None = None, guard_s: float = GUARD_S
) -> None:
    """The start-up handshake with a simulated plant (``rigctl sim``) on ``channel``: returns once a frame of
    every message the plant's nodes send has been seen, i.e. the plant is up and publishing everything rigctl
    needs. Fails if ``proc`` exits first, or after ``guard_s`` (a hung plant, not a slow one)."""
    bus = open_socketcan(channel, PLANT_IDS)
    seen: set[int] = set()
    try:
        deadline = time.monotonic() + guard_s
        while seen != PLANT_IDS:
            _fail_if_exited(proc, "rigctl sim", "the plant had sent every message")
            if time.monotonic() > deadline:
                missing = sorted(DB.get_message_by_frame_id(i).name for i in PLANT_IDS - seen)
                pytest.fail(f"the simulated plant on {channel} never sent {missing} within {guard_s:g} s")
            msg = bus.recv(0.5)
            if msg is not None and not msg.is_error_frame:
                seen.add(msg.arbitration_id)
    finally:
        bus.shutdown()


def wait_for_rigctl_state(
    bus: can.BusABC, states: set[int], proc: subprocess.Popen[str] | None = None, guard_s: float = GUARD_S
) -> int:
    """Wait until rigctl's heartbeat (on ``bus``, which must receive HEARTBEAT_ID) reports one of ``states``
    (:class:`rigctl.drivers.safety.ControllerState` values); returns it."""
    msg_def = DB.get_message_by_frame_id(HEARTBEAT_ID)
    deadline = time.monotonic() + guard_s
    while True:
        _fail_if_exited(proc, "rigctl run", f"its heartbeat reported a state in {sorted(states)}")
        if time.monotonic() > deadline:
            pytest.fail(f"rigctl's heartbeat never reported a state in {sorted(states)} within {guard_s:g} s")
        msg = bus.recv(0.5)
        if msg is None or msg.arbitration_id != HEARTBEAT_ID or msg.is_error_frame:
            continue
        state = int(msg_def.decode(bytes(msg.data), decode_choices=False)["State"])  # type: ignore[arg-type]
        if state in states:
            return state


GUEST_TIME_SCALE = 10
"""Inside the guest the wall-clock rig runs in slow motion: every DBC cycle time, the model frame and the
control period × this (see :func:`wallclock_rig_yaml`)."""


def slow_motion_dbc(path: Path, scale: int) -> Path:
    """drivers/rig.dbc with every ``GenMsgCycleTime`` and ``GenMsgStartDelayTime`` × ``scale`` (same messages, layouts and IDs, so
    ``cantools decode drivers/rig.dbc`` still decodes every frame)."""
    text = dbc_path().read_text()
    text, n = re.subn(
        r'^(BA_ "GenMsgCycleTime" BO_ \d+ )(\d+);',
        lambda m: f"{m.group(1)}{int(m.group(2)) * scale};",
        text,
        flags=re.MULTILINE,
    )
    assert n == len(DB.messages), "every message of the contract has a cycle time"
    text = re.sub(  # the phases scale with the cycles (a start delay is a whole number of model frames)
        r'^(BA_ "GenMsgStartDelayTime" BO_ \d+ )(\d+);',
        lambda m: f"{m.group(1)}{int(m.group(2)) * scale};",
        text,
        flags=re.MULTILINE,
    )
    path.write_text(text)
    return path


def wallclock_rig_yaml(path: Path) -> Path:
    """The shipped rig config with wall-clock tolerances for loaded CI machines, written to ``path``.

    Everywhere: the loop watchdog at its 1 s maximum, a 1 s stale floor, the nodes' RIGCTL-heartbeat timeout
    at 2 s (as tests/e2e's ``tolerant_rig_yaml``).

    Inside the User-Mode Linux guest also slow motion, ×``GUEST_TIME_SCALE``: the DBC's cycle times (a copy
    of drivers/rig.dbc beside ``path``), the plant's model frame (10 ms) and the control period (100 Hz).
    Why: the guest has one CPU (UML 6.1 has no SMP) on which every system call and page fault is a ptrace
    round trip through the host, so it slows down with the host's load much more than a process there does.
    Measured on a 2-core host at load 12–14 (other jobs): at the real rates the plant process alone got
    through a third of its 1 ms frames in time, and a node's catch-up after a stall ran seconds of model
    time past rigctl's heartbeat (e-stop, "rigctl heartbeat lost"); at 4× slower, still 60 % of frames late;
    at 10× slower, the two-process run ended ``ok`` (lockstep at 10×: the paper's 50 km/h case still ``ok``,
    stop in 4.7 s instead of 2.4 s). The valve's lag and dead time are slowed ×10 as well: rigctl's
    valve-tracking watchdog allows 0.1 bar beyond the healthy valves' envelope, the envelope widened by the
    reading's possible age (the stale floor), and a plant process behind the loop moved further than that at
    the valve's real speed (the step to its 1 bar regulated minimum; with the old 0.5 bar for 20 ms too). The stale floor at its 5 s maximum, the nodes' timeout at 5 s and 30 s
    for pre-flight cover the start-up of two Python processes there. What these tests check — frames on a
    real SocketCAN bus between two processes, filters, errors, the safe state and its cause, logs, can-utils
    — does not depend on the rates; the rates themselves are tested on the virtual bus and in lockstep."""
    data = yaml.safe_load(default_rig_config().read_text())
    loop = data.setdefault("loop", {})
    safety = data.setdefault("safety", {})
    sim = data.setdefault("sim", {})
    timing = sim.setdefault("timing", {})
    loop["overrun_trip_s"] = 1.0
    safety["stale_floor_realtime_s"] = 1.0
    timing["heartbeat_timeout_s"] = 2.0
    if IN_GUEST:
        k = GUEST_TIME_SCALE
        data.setdefault("can", {})["dbc"] = str(slow_motion_dbc(path.with_suffix(".dbc"), k))
        sim["frame_s"] = 0.001 * k
        loop["rate_hz"] = 1000.0 / k
        # the valve too: its lag and dead time (the plant's, which rigctl's valve-tracking watchdog predicts
        # the pressure with) and the simulated valve controller's own fault timer
        valve = data.setdefault("plant", {}).setdefault("valve", {})
        valve["time_constant_s"] = float(valve.get("time_constant_s", 0.05)) * k
        valve["dead_time_s"] = float(valve.get("dead_time_s", 0.015)) * k
        sim_valve = sim.setdefault("valve", {})
        sim_valve["tracking_timeout_s"] = float(sim_valve.get("tracking_timeout_s", 0.5)) * k
        safety["stale_floor_realtime_s"] = 5.0
        safety["preflight_timeout_s"] = 30.0
        timing["heartbeat_timeout_s"] = 5.0
    path.write_text(yaml.safe_dump(data))
    return path


def hil_manoeuvre_yaml(path: Path) -> Path:
    """The manoeuvre of the two-process tests: the paper's 50 km/h, 12 t case with anti-skid, but a gentler
    brake law inside the guest (4 bar over a 4 s ramp instead of 8 bar over 1 s). rigctl's valve-tracking
    watchdog compares the measured pressure with where the healthy valves can be after the commands (widened
    by the reading's possible age); a plant process that the guest holds back 0.2 s behind the loop lags
    1.6 bar on an 8 bar/s ramp, but 0.2 bar on a 1 bar/s one."""
    data: dict[str, Any] = {
        "name": "vcan-hil",
        "v0_kmh": 50,
        "axle_load_t": 12,
        "brake": {"pressure_bar": 8.0, "ramp_s": 1.0},
        "antiskid": {"enabled": True, "controller": "default"},
    }
    if IN_GUEST:
        data["brake"] = {"pressure_bar": 4.0, "ramp_s": 4.0}
    path.write_text(yaml.safe_dump(data))
    return path


@contextlib.contextmanager
def sim_process(
    rig_yaml: Path, channel: str = VCAN0, *extra: str, wait: bool = True
) -> Iterator[subprocess.Popen[str]]:
    """``rigctl sim --channel CHANNEL`` as its own process (stopped with SIGTERM at the end; its JSON summary
    is then on its stdout); waits for the plant's handshake unless ``wait`` is False."""
    proc = subprocess.Popen(
        rigctl(
            "sim",
            "--interface",
            "socketcan",
            "--channel",
            channel,
            "--config",
            str(rig_yaml),
            "--json",
            *extra,
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        if wait:
            wait_for_plant(channel, proc)
        yield proc
    finally:
        if proc.poll() is None:
            proc.terminate()
        try:
            proc.wait(timeout=GUARD_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@contextlib.contextmanager
def tool_process(*argv: str, stdout: Any = subprocess.PIPE) -> Iterator[subprocess.Popen[str]]:
    """A can-utils tool (``candump``, ``canbusload``, ...) running beside the test; interrupted (SIGINT, as at
    the terminal) at the end so it flushes its output."""
    proc = subprocess.Popen(list(argv), stdout=stdout, stderr=subprocess.PIPE, text=True)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(2)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


CAN_UTILS = ("candump", "cansend", "cangen", "canbusload", "canplayer")

CANDUMP_RCVBUF = 16 * 1024 * 1024
"""candump's socket receive buffer (``-r``; as root beyond ``rmem_max``): tens of thousands of frames, so a
reader the guest deschedules for seconds on a loaded host does not lose frames."""
SENTINEL_ID = 0x7FF
"""The end-of-capture frame (an ID outside the contract, which rigctl's kernel filters keep out)."""


def fast_dir(fallback: Path) -> Path:
    """Where a capture is written while it runs: inside the guest its own tmpfs (``/dev/shm``; a write per
    line through hostfs to the host's disk is a slow round trip there), elsewhere ``fallback``."""
    shm = Path("/dev/shm")
    if IN_GUEST and shm.is_dir():
        return Path(tempfile.mkdtemp(prefix="rigctl-vcan-", dir=shm))
    return fallback


class Candump:
    """``candump -L`` beside a test, as a rig engineer runs it, with a complete end: :meth:`stop` puts a
    sentinel frame on the bus after everything else and waits until candump has written it — candump reads
    its socket in order, so every frame before the sentinel is then in the file — and only then stops it.
    (Stopping it with SIGINT at some moment loses what is still in its socket buffer: it exits at once.)

    Options: ``-d`` reports the kernel's drop counter (``DROPCOUNT:`` lines: frames its socket buffer had
    no room for), ``-r`` a 16 MiB receive buffer; output line-buffered into :func:`fast_dir`."""

    def __init__(self, channel: str, out: Path) -> None:
        self.channel = channel
        self.out = out
        self._dir = fast_dir(out.parent)
        self._live = self._dir / out.name if self._dir != out.parent else out
        self._fh = self._live.open("w")
        self.proc = subprocess.Popen(
            ["stdbuf", "-oL", "candump", "-L", "-d", "-r", str(CANDUMP_RCVBUF), channel],
            stdout=self._fh,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.frames: list[str] = []
        """The captured frame lines (after :meth:`stop`; the sentinel and DROPCOUNT lines taken out)."""
        self.drops: list[str] = []

    def _lines(self) -> list[str]:
        return self._live.read_text().splitlines() if self._live.exists() else []

    def started(self, guard_s: float = GUARD_S) -> None:
        """Wait until candump receives (a first sentinel seen): frames sent after this are captured."""
        self._sentinel_seen(b"\x00", guard_s)

    def _sentinel_seen(self, data: bytes, guard_s: float) -> None:
        tag = f"{SENTINEL_ID:03X}#{data.hex().upper()}"
        bus = open_socketcan(self.channel, {SENTINEL_ID})
        try:
            deadline = time.monotonic() + guard_s
            next_send = 0.0
            while not any(ln.split(" ")[-1] == tag for ln in self._lines()):
                _fail_if_exited(self.proc, "candump", f"it had captured {tag}")  # type: ignore[arg-type]
                now = time.monotonic()
                if now > deadline:
                    pytest.fail(f"candump on {self.channel} never captured {tag} within {guard_s:g} s")
                if now >= next_send:  # again now and then: one sent before candump's socket was open is lost
                    bus.send(can.Message(arbitration_id=SENTINEL_ID, data=data, is_extended_id=False))
                    next_send = now + 2.0
                time.sleep(0.05)
        finally:
            bus.shutdown()

    def stop(self, guard_s: float = GUARD_S) -> Candump:
        if self.proc.poll() is None:
            self._sentinel_seen(b"\xff", guard_s)
            self.proc.send_signal(2)
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._fh.close()
        lines = self._lines()
        if self._live != self.out:
            self.out.write_text("\n".join(lines) + "\n")
            shutil.rmtree(self._dir, ignore_errors=True)
        self.drops = [ln for ln in lines if ln.startswith("DROPCOUNT")]
        sentinel = f" {SENTINEL_ID:03X}#"
        self.frames = [ln for ln in lines if not ln.startswith("DROPCOUNT") and sentinel not in ln]
        return self

    def __enter__(self) -> Candump:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.proc.poll() is None:  # a test that failed before stop(): do not leave candump behind
            self.proc.kill()
            self.proc.wait()
            self._fh.close()


def cantools_decode(lines: list[str]) -> list[str]:
    """``cantools decode --single-line`` of candump ``-L`` lines with the project's DBC: one output line per
    input line (the tool a rig engineer would pipe a capture through)."""
    proc = subprocess.run(
        ["cantools", "decode", "--single-line", str(dbc_path())],
        input="\n".join(lines) + "\n",
        capture_output=True,
        text=True,
        timeout=GUARD_S,
    )
    assert proc.returncode == 0, proc.stderr
    decoded = proc.stdout.splitlines()
    assert len(decoded) == len(lines)
    return decoded


def need_can_utils() -> None:
    missing = [t for t in CAN_UTILS if shutil.which(t) is None]
    if missing:
        pytest.skip(f"can-utils not installed ({', '.join(missing)} missing): apt-get install can-utils")


def ip(*args: str) -> None:
    """``ip ARGS`` (iproute2), failing the test with its message."""
    out = subprocess.run(["ip", *args], capture_output=True, text=True)
    if out.returncode != 0:
        pytest.fail(f"ip {' '.join(args)}: {out.stderr.strip()}")


def tc(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["tc", *args], capture_output=True, text=True)


def can_admin(iface: str) -> str | None:
    """Why this process cannot reconfigure ``iface`` (None when it can): the scratch-bus tests take it down,
    change its queue and qdisc, which needs root and iproute2."""
    if not iface_exists(iface):
        return f"no {iface} interface here ({HOW}; .ci/vcan-vm.sh creates vcan0 and vcan1)"
    if os.geteuid() != 0:
        return f"reconfiguring {iface} needs root (ip link, tc)"
    if shutil.which("ip") is None or shutil.which("tc") is None:
        return "iproute2 (ip, tc) not installed"
    return None


@contextlib.contextmanager
def scratch_iface(name: str = SCRATCH) -> Iterator[str]:
    """The scratch bus, restored afterwards (up, default queue length, no qdisc) whatever the test did."""
    why = can_admin(name)
    if why:
        pytest.skip(why)
    try:
        yield name
    finally:
        tc("qdisc", "del", "dev", name, "root")
        subprocess.run(["ip", "link", "set", name, "txqueuelen", "1000"], capture_output=True)
        subprocess.run(["ip", "link", "set", name, "up"], capture_output=True)


def short_manoeuvre_yaml(path: Path) -> Path:
    """A short manoeuvre for the tests that end a run early on purpose (a fault injected during spin-up):
    20 km/h full scale (2.5 m/s on the rig: spin-up under a second, a safe stop in about as long)."""
    data = {
        "name": "vcan-short",
        "v0_kmh": 20,
        "axle_load_t": 12,
        "brake": {"pressure_bar": 4.0, "ramp_s": 2.0},
        "antiskid": {"enabled": True, "controller": "default"},
    }
    path.write_text(yaml.safe_dump(data))
    return path


def run_argv(rig_yaml: Path, manoeuvre: Path, log_dir: Path, channel: str = VCAN0) -> list[str]:
    """``rigctl run MANOEUVRE --backend can --channel CHANNEL --json``: the one command line of a rigctl
    process against a plant on a SocketCAN bus (the HIL test runs it to the end, the fault tests in the
    background)."""
    return rigctl(
        "run",
        str(manoeuvre),
        "--backend",
        "can",
        "--interface",
        "socketcan",
        "--channel",
        channel,
        "--rig",
        str(rig_yaml),
        "--json",
        "--log-dir",
        str(log_dir),
    )


def run_process(
    rig_yaml: Path, manoeuvre: Path, log_dir: Path, channel: str = VCAN0
) -> subprocess.Popen[str]:
    """:func:`run_argv` as its own process."""
    return subprocess.Popen(
        run_argv(rig_yaml, manoeuvre, log_dir, channel),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def trip_kind(summary: dict[str, Any]) -> str:
    """The trip's kind where the summary carries one (``rigctl.base.trips``), else its cause sentence."""
    trip = summary.get("trip")
    if isinstance(trip, dict) and trip.get("kind"):
        return str(trip["kind"])
    return str(summary.get("cause") or "")


# ------------------------------------------------------------------------------------------- guest stalls
STALL_S = 0.25
"""A stall: the test process's own 20 ms sleeps woke this much late (the guest's scheduler wakes a sleeping
thread within milliseconds even beside two busy processes). Below every wall-clock tolerance that can end a
run of these tests (loop watchdog 1 s, stale floor 1-5 s, node timeouts 2-5 s, valve tracking with the
valve in slow motion ~0.1-0.2 s of plant lag)."""
ATTEMPTS = 3
"""Attempts of a multi-process test when the earlier ones went wrong during a measured stall."""

T = TypeVar("T")


class StallWatch:
    """A daemon thread that sleeps ``tick_s`` again and again and records how late it wakes: how long this
    machine (the guest, for a test inside it) stood still. CPU cost: one wake-up per tick."""

    def __init__(self, tick_s: float = 0.02) -> None:
        self.tick_s = tick_s
        self.max_gap_s = 0.0
        self.stalls: list[float] = []
        """Every gap of at least ``STALL_S`` (seconds late)."""
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="stall-watch", daemon=True)

    def _watch(self) -> None:
        last = time.monotonic()
        while not self._stop.wait(self.tick_s):
            now = time.monotonic()
            late = now - last - self.tick_s
            last = now
            self.max_gap_s = max(self.max_gap_s, late)
            if late >= STALL_S:
                self.stalls.append(late)

    def __enter__(self) -> StallWatch:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=GUARD_S)

    @property
    def stalled(self) -> bool:
        return bool(self.stalls)

    def describe(self) -> str:
        if not self.stalls:
            return f"no stall (longest gap {self.max_gap_s:.2f} s)"
        return (
            f"{len(self.stalls)} stall(s) of the machine, longest {max(self.stalls):.1f} s "
            f"(total {sum(self.stalls):.1f} s)"
        )


def held_up(summary: dict[str, Any], watch: StallWatch) -> bool:
    """The machine stood still during a run: the watch saw it, or rigctl's loop measured one of its own cycles
    taking ``STALL_S`` or more of wall time (computing or starting late: its median is about a millisecond;
    the guest deschedules one process for seconds while the test process, sleeping, still wakes on time)."""
    loop = summary.get("loop") or {}
    worst = max(float(loop.get("compute_max_s") or 0.0), float(loop.get("late_max_s") or 0.0))
    return watch.stalled or worst >= STALL_S


def _brief(result: object) -> str:
    """What went wrong in an attempt: its run summary's cause and the loop's worst cycle, if it has one."""
    summary = getattr(result, "summary", None)
    if summary is None and isinstance(result, tuple):
        summary = next((x for x in result if isinstance(x, dict)), None)
    if not isinstance(summary, dict):
        return f"{result!r:.400}"
    loop = summary.get("loop") or {}
    return (
        f"result {summary.get('result')}, cause {summary.get('cause')!r}, loop: worst compute "
        f"{loop.get('compute_max_s')} s, worst lateness {loop.get('late_max_s')} s, "
        f"{loop.get('overruns')} overruns in {loop.get('cycles')} cycles"
    )


def unless_stalled(
    attempt: Callable[[int], T],
    good: Callable[[T], bool],
    what: str,
    *,
    explained: Callable[[T, StallWatch], bool] | None = None,
    attempts: int = ATTEMPTS,
) -> T:
    """``attempt(k)`` (k = 0, 1, ...) under a :class:`StallWatch`; returns the first result that is
    ``good``, or the first bad one that the machine does not explain, or the last one. Explained (default):
    the watch measured a stall; ``explained(result, watch)`` for evidence of another kind (candump's kernel
    drop counter). The caller then asserts on the result exactly as on a single run, so a bad one fails with
    its own message. Retries are printed (pytest shows them with the test's output)."""
    why = explained or (lambda _r, w: w.stalled)
    result: T | None = None
    for k in range(attempts):
        with StallWatch() as watch:
            result = attempt(k)
        if good(result) or not why(result, watch) or k == attempts - 1:
            if k:
                print(f"{what}: attempt {k + 1} of {attempts} accepted ({watch.describe()})")
            return result
        print(
            f"{what}: attempt {k + 1} went wrong while the machine stood still (test process's watch: "
            f"{watch.describe()}; or the run's own statistics, see held_up): {_brief(result)}; again"
        )
    assert result is not None
    return result
