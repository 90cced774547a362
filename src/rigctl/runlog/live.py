"""Rerun views of a run: live while it runs (batched, off the control thread) and of a finished log.

Why batching: one ``rr.log`` call costs tens of µs in Python, far too much for a 1 kHz control thread. The run
log's writer thread forwards records here (one deque append each); a viewer thread wakes every ``batch_s``,
turns what arrived into columns and sends each series with one ``send_columns`` call.

The same ``send_state_columns`` / ``blueprint`` serve ``rigctl view RUN.mcap``, so a finished log looks exactly
like the live view (Rerun's own MCAP importer does not plot JSON channels).

Entities (timelines ``run_time``, seconds since the first message, and ``log_time``, Unix-epoch):
``speeds/roller``, ``speeds/wheel``, ``creepage``, ``pressure/cmd``, ``pressure/measured``, ``force/brake``,
``force/adhesion``, ``adhesion/vs_creepage`` (points: x = creepage in %, y = −adhesion; the 2-D view's y axis
points down, so up is more adhesion; adhesion is μ in % when the normal force is known — from the ``run``
metadata's ``mass_kg`` — else the adhesion force in N), ``events`` and ``phase`` (text logs), ``state/<field>`` (the other numeric state
fields), ``control/<name>/<field>``, ``truth/<field>``.
"""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import threading
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from rigctl.base.errors import ConfigError, RigctlError

if TYPE_CHECKING:
    import rerun as rr
    import rerun.blueprint as rrb

    from rigctl.runlog.reader import Run

RerunMode = Literal["off", "spawn", "connect", "save"]
DEFAULT_CONNECT_URL = "rerun+http://127.0.0.1:9876/proxy"
APPLICATION_ID = "rigctl"
RUN_TIME = "run_time"
LOG_TIME = "log_time"

# /rig/state field → entity path of the dashboard series
SERIES: dict[str, str] = {
    "roller_speed_mps": "speeds/roller",
    "wheel_speed_mps": "speeds/wheel",
    "creepage": "creepage",
    "pressure_cmd_bar": "pressure/cmd",
    "pressure_bar": "pressure/measured",
    "brake_force_n": "force/brake",
    "adhesion_force_n": "force/adhesion",
}
SCATTER = "adhesion/vs_creepage"
_LEVELS = {0: "INFO", 1: "DEBUG", 2: "INFO", 3: "WARN", 4: "ERROR", 5: "CRITICAL"}


@dataclass(frozen=True, slots=True)
class RerunSpec:
    """Where the live view goes: ``off``, ``spawn`` (a local viewer, 127.0.0.1 only), ``connect`` to a
    running viewer's gRPC ``url``, or ``save`` to an ``.rrd`` file at ``path``."""

    mode: RerunMode = "off"
    url: str | None = None
    path: Path | None = None

    @classmethod
    def parse(cls, text: str) -> RerunSpec:
        """Parse ``spawn|connect[=URL]|save=FILE|off`` (the ``--rerun`` option)."""
        head, sep, arg = text.strip().partition("=")
        if head == "off" and not sep:
            return cls("off")
        if head == "spawn" and not sep:
            return cls("spawn")
        if head == "connect":
            return cls("connect", url=arg or DEFAULT_CONNECT_URL)
        if head == "save" and arg:
            return cls("save", path=Path(arg))
        raise ConfigError(f"--rerun {text!r}: expected spawn, connect[=URL], save=FILE or off")


def parse_rerun_spec(text: str) -> RerunSpec:
    """``RerunSpec.parse`` as a function (usable as an argparse ``type``)."""
    return RerunSpec.parse(text)


def blueprint() -> rrb.Blueprint:
    """The dashboard: speeds, creepage, pressure command and measured, forces, adhesion against creepage,
    events; controller internals and ground truth below."""
    import rerun.blueprint as rrb

    all_time = rrb.VisibleTimeRange(
        RUN_TIME, start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative()
    )
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Grid(
                rrb.TimeSeriesView(origin="/speeds", name="Speeds (m/s)"),
                rrb.TimeSeriesView(origin="/creepage", name="Creepage"),
                rrb.TimeSeriesView(origin="/pressure", name="Pressure cmd / measured (bar)"),
                rrb.TimeSeriesView(origin="/force", name="Brake and adhesion force (N)"),
                rrb.Spatial2DView(
                    origin="/adhesion", name="Adhesion vs creepage % (up = more)", time_ranges=all_time
                ),
                rrb.TextLogView(contents=["/events", "/phase"], name="Events"),
                grid_columns=3,
            ),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin="/control", name="Controller"),
                rrb.TimeSeriesView(origin="/truth", name="Ground truth"),
                rrb.TimeSeriesView(origin="/state", name="Other state"),
            ),
            row_shares=[3, 1],
        ),
        rrb.TimePanel(timeline=RUN_TIME),
        collapse_panels=False,
    )


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


VIEWER_EXTRA_HINT = "install the viewer extra: pip install 'rigctl[viewer]'"
SAVE_HINT = "use --rerun save=RUN.rrd and open it later with `rerun RUN.rrd` on a machine with a screen"


class ViewerError(RigctlError):
    """The Rerun view cannot be opened; the message says why and what to do instead."""


def rerun_available() -> bool:
    import importlib.util

    return importlib.util.find_spec("rerun") is not None


def _has_display() -> bool:
    if sys.platform != "linux":
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _host_port(url: str) -> tuple[str, int]:
    from urllib.parse import urlsplit

    parts = urlsplit(url.replace("rerun+", "", 1))
    return parts.hostname or "127.0.0.1", parts.port or 9876


def _listening(host: str, port: int, timeout_s: float = 0.5) -> bool:
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except OSError:
        return False


def viewer_problem(spec: RerunSpec) -> str | None:
    """Why ``spec`` cannot work here (and what to do instead), or None. Checked before a run starts, so a
    missing viewer is one line on stderr, never a traceback or a changed exit code."""
    if spec.mode == "off":
        return None
    if not rerun_available():
        return f"rerun-sdk is not installed ({VIEWER_EXTRA_HINT})"
    if spec.mode == "spawn" and not _has_display():
        return f"no display to open a viewer on (DISPLAY and WAYLAND_DISPLAY are unset): {SAVE_HINT}"
    if spec.mode == "connect":
        url = spec.url or DEFAULT_CONNECT_URL
        host, port = _host_port(url)
        if not _listening(host, port):
            return (
                f"no Rerun viewer listening at {url}: start one first (`rerun`, or `python -m rerun`), "
                f"or {SAVE_HINT.removeprefix('use ')}"
            )
    if spec.mode == "save":
        assert spec.path is not None
        try:
            spec.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            return f"cannot create {spec.path.parent}: {exc.strerror or exc}"
        if not os.access(spec.path.parent, os.W_OK):
            return f"{spec.path.parent} is not writable: save the .rrd somewhere else"
    return None


def spawn_viewer(port: int | None = None, wait_s: float = 5.0) -> tuple[str, subprocess.Popen[bytes]]:
    """Start a native Rerun viewer listening on 127.0.0.1 only; return its gRPC URL and the process, once it
    accepts connections (a viewer that exits at start, or never listens, is a ViewerError).

    Why not ``rr.spawn``: its viewer binds 0.0.0.0 (the rerun CLI's default), and the rig PC must not
    expose a server to the lab network.
    """
    import time

    port = port or _free_port()
    cmd = [sys.executable, "-m", "rerun", "--port", str(port), "--bind", "127.0.0.1"]
    env = {**os.environ, "RERUN_APP_ONLY": "true"}
    proc = subprocess.Popen(
        cmd,
        env=env,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline:
        code = proc.poll()
        if code is not None:
            err = proc.stderr.read().decode(errors="replace").strip().splitlines() if proc.stderr else []
            last = err[-1] if err else ""
            raise ViewerError(
                f"the Rerun viewer exited at start (code {code}{': ' + last if last else ''}): {SAVE_HINT}"
            )
        if _listening("127.0.0.1", port, 0.2):
            if proc.stderr is not None:
                proc.stderr.close()  # nothing reads it from here on: the viewer must not block on a full pipe
            return f"rerun+http://127.0.0.1:{port}/proxy", proc
        time.sleep(0.1)
    proc.terminate()
    raise ViewerError(f"the Rerun viewer did not start listening within {wait_s:g} s: {SAVE_HINT}")


def open_recording(spec: RerunSpec, recording_name: str) -> rr.RecordingStream:
    """A recording stream sending to where ``spec`` says, with the dashboard blueprint as default.

    Raises ViewerError (saying what to do) when ``spec`` cannot work here (see :func:`viewer_problem`)."""
    problem = viewer_problem(spec)
    if problem is not None:
        raise ViewerError(problem)
    import rerun as rr

    rec = rr.RecordingStream(APPLICATION_ID)
    rec.send_recording_name(recording_name)
    bp = blueprint()
    if spec.mode == "save":
        assert spec.path is not None
        rec.save(spec.path, default_blueprint=bp)
    elif spec.mode == "connect":
        rec.connect_grpc(spec.url or DEFAULT_CONNECT_URL, default_blueprint=bp)
    elif spec.mode == "spawn":
        url, _proc = spawn_viewer()
        rec.connect_grpc(url, default_blueprint=bp)
    else:
        raise ConfigError(f"rerun mode {spec.mode!r} has no recording")
    return rec


def close_recording(rec: rr.RecordingStream, timeout_s: float = 10.0) -> str | None:
    """Flush and disconnect; the error text if the viewer went away (nothing raises)."""
    try:
        rec.flush(timeout_sec=timeout_s)
    except Exception as exc:
        with contextlib.suppress(Exception):
            rec.disconnect()
        return str(exc)
    with contextlib.suppress(Exception):
        rec.disconnect()
    return None


def _indexes(log_time_ns: np.ndarray, t0_ns: int) -> list[rr.TimeColumn]:
    import rerun as rr

    return [
        rr.TimeColumn(RUN_TIME, duration=(log_time_ns - t0_ns).astype(np.float64) * 1e-9),
        rr.TimeColumn(LOG_TIME, timestamp=log_time_ns.astype("datetime64[ns]")),
    ]


def send_scalar_columns(
    rec: rr.RecordingStream, entity: str, log_time_ns: np.ndarray, values: np.ndarray, t0_ns: int
) -> None:
    import rerun as rr

    values = np.asarray(values, dtype=np.float64)
    ok = np.isfinite(values)
    if not np.any(ok):
        return
    rec.send_columns(
        entity, indexes=_indexes(log_time_ns[ok], t0_ns), columns=rr.Scalars.columns(scalars=values[ok])
    )


def send_state_columns(
    rec: rr.RecordingStream, cols: Mapping[str, np.ndarray], t0_ns: int, normal_force_n: float | None = None
) -> None:
    """Send ``/rig/state`` columns: the dashboard series, the adhesion scatter, the other numeric fields.

    The scatter's adhesion is μ in % when the total normal force is known (``normal_force_n`` in the record
    or given here), else the adhesion force in N."""
    import rerun as rr

    t_ns = np.asarray(cols["log_time_ns"], dtype=np.int64)
    if t_ns.size == 0:
        return
    for field, entity in SERIES.items():
        if field in cols:
            send_scalar_columns(rec, entity, t_ns, cols[field], t0_ns)
    if "creepage" in cols and "adhesion_force_n" in cols:
        creep = np.asarray(cols["creepage"], dtype=np.float64)
        adh = np.asarray(cols["adhesion_force_n"], dtype=np.float64)
        if "normal_force_n" in cols:
            adh = 100.0 * adh / np.asarray(cols["normal_force_n"], dtype=np.float64)
        elif normal_force_n:
            adh = 100.0 * adh / normal_force_n
        ok = np.isfinite(creep) & np.isfinite(adh)
        if np.any(ok):
            pos = np.column_stack([100.0 * creep[ok], -adh[ok]])
            rec.send_columns(
                SCATTER, indexes=_indexes(t_ns[ok], t0_ns), columns=rr.Points2D.columns(positions=pos)
            )
    for field, values in cols.items():
        if field in SERIES or field in ("log_time_ns", "phase", "t_s"):
            continue
        arr = np.asarray(values)
        if arr.dtype.kind in "fiub":
            send_scalar_columns(rec, f"state/{field}", t_ns, arr.astype(np.float64), t0_ns)


def send_phase_changes(rec: rr.RecordingStream, t_ns: np.ndarray, phases: Sequence[str], t0_ns: int) -> None:
    import rerun as rr

    if not len(phases):
        return
    idx = [0] + [i for i in range(1, len(phases)) if phases[i] != phases[i - 1]]
    rec.send_columns(
        "phase",
        indexes=_indexes(np.asarray(t_ns)[idx], t0_ns),
        columns=rr.TextLog.columns(text=[f"phase: {phases[i]}" for i in idx], level=["INFO"] * len(idx)),
    )


def send_events(
    rec: rr.RecordingStream, t_ns: np.ndarray, levels: Sequence[int], texts: Sequence[str], t0_ns: int
) -> None:
    import rerun as rr

    if not len(texts):
        return
    rec.send_columns(
        "events",
        indexes=_indexes(np.asarray(t_ns, dtype=np.int64), t0_ns),
        columns=rr.TextLog.columns(text=list(texts), level=[_LEVELS.get(int(lv), "INFO") for lv in levels]),
    )


def send_record_columns(
    rec: rr.RecordingStream, prefix: str, cols: Mapping[str, np.ndarray], t0_ns: int
) -> None:
    """Every numeric field of a record channel as ``<prefix>/<field>`` time series."""
    t_ns = np.asarray(cols.get("log_time_ns", ()), dtype=np.int64)
    for field, values in cols.items():
        arr = np.asarray(values)
        if field != "log_time_ns" and arr.dtype.kind in "fiub":
            send_scalar_columns(rec, f"{prefix}/{field}", t_ns, arr.astype(np.float64), t0_ns)


def _columns(times: list[int], recs: list[Mapping[str, Any]]) -> dict[str, np.ndarray]:
    from rigctl.runlog.reader import records_to_columns

    return records_to_columns(times, [dict(r) for r in recs])


def send_run(rec: rr.RecordingStream, run: Run) -> None:
    """A finished run log, in full, with the live view's entities (``rigctl view``)."""
    t0 = run.start_ns
    if "log_time_ns" in run.state and len(run.state["log_time_ns"]):
        send_state_columns(rec, run.state, t0, run.total_normal_force_n())
        if "phase" in run.state:
            send_phase_changes(rec, run.state["log_time_ns"], [str(p) for p in run.state["phase"]], t0)
    for name, cols in run.control.items():
        send_record_columns(rec, f"control/{name}", cols, t0)
    if len(run.truth.get("log_time_ns", ())):
        send_record_columns(rec, "truth", run.truth, t0)
    send_events(
        rec,
        np.asarray([e.log_time_ns for e in run.events], dtype=np.int64),
        [e.level for e in run.events],
        [e.message for e in run.events],
        t0,
    )


class LiveView:
    """The viewer thread: takes records (one deque append each), sends them to Rerun in batches."""

    def __init__(self, spec: RerunSpec, recording_name: str, batch_s: float = 0.1) -> None:
        self.error: BaseException | None = None
        try:
            self._rec: rr.RecordingStream | None = open_recording(spec, recording_name)
        except Exception as exc:  # the live view must never stop a run: say why, run on without it
            self._rec = None
            self.error = exc
            print(f"rigctl: live view off: {exc}", file=sys.stderr)
        self._queue: deque[tuple[Any, ...]] = deque()
        self._stop = threading.Event()
        self._batch_s = batch_s
        self._t0_ns: int | None = None
        self._last_phase: str | None = None
        self._normal_force_n: float | None = None
        self._thread = threading.Thread(target=self._run, name="rigctl-rerun", daemon=True)
        if self._rec is not None:
            self._thread.start()

    @property
    def active(self) -> bool:
        return self._rec is not None and self.error is None

    def state(self, log_time_ns: int, rec: Mapping[str, Any]) -> None:
        if self.active:
            self._queue.append(("s", log_time_ns, rec))

    def control(self, log_time_ns: int, name: str, rec: Mapping[str, Any]) -> None:
        if self.active:
            self._queue.append(("c", log_time_ns, rec, name))

    def truth(self, log_time_ns: int, rec: Mapping[str, Any]) -> None:
        if self.active:
            self._queue.append(("t", log_time_ns, rec))

    def event(self, log_time_ns: int, level: int, text: str) -> None:
        if self.active:
            self._queue.append(("e", log_time_ns, level, text))

    def metadata(self, name: str, data: Mapping[str, object]) -> None:
        """Metadata as the run log writes it; the braked ``mass_kg`` gives the normal force for μ."""
        mass = data.get("mass_kg")
        try:
            value = float(mass)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            return
        if value > 0:
            from rigctl.runlog.reader import STANDARD_GRAVITY_MPS2

            self._normal_force_n = value * STANDARD_GRAVITY_MPS2

    def close(self) -> None:
        """Send what is left, then flush and disconnect the recording. Never raises: a viewer that went away
        is one line on stderr (the run and its log are unaffected)."""
        if self._rec is None:
            return
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        problems = [str(x) for x in (self.error, close_recording(self._rec)) if x]
        if problems:
            text = "; ".join(problems)
            print(f"rigctl: live view stopped: {text} (the run and its log are unaffected)", file=sys.stderr)
        self._queue.clear()

    def _run(self) -> None:
        try:
            while True:
                stopping = self._stop.is_set()
                self._send_batch()
                if stopping and not self._queue:
                    return
                self._stop.wait(self._batch_s)
        except Exception as exc:  # the live view must never take the run log down
            self.error = exc

    def _send_batch(self) -> None:
        items: list[tuple[Any, ...]] = []
        while self._queue:
            items.append(self._queue.popleft())
        if not items or self._rec is None:
            return
        if self._t0_ns is None:
            self._t0_ns = int(items[0][1])
        t0 = self._t0_ns
        state_t: list[int] = []
        state_r: list[Mapping[str, Any]] = []
        truth_t: list[int] = []
        truth_r: list[Mapping[str, Any]] = []
        control: dict[str, tuple[list[int], list[Mapping[str, Any]]]] = {}
        ev_t: list[int] = []
        ev_l: list[int] = []
        ev_m: list[str] = []
        for item in items:
            kind = item[0]
            if kind == "s":
                state_t.append(item[1])
                state_r.append(item[2])
            elif kind == "t":
                truth_t.append(item[1])
                truth_r.append(item[2])
            elif kind == "c":
                ts, rs = control.setdefault(item[3], ([], []))
                ts.append(item[1])
                rs.append(item[2])
            else:
                ev_t.append(item[1])
                ev_l.append(item[2])
                ev_m.append(item[3])
        rec = self._rec
        if state_t:
            cols = _columns(state_t, state_r)
            send_state_columns(rec, cols, t0, self._normal_force_n)
            if "phase" in cols:
                self._send_phases(cols["log_time_ns"], [str(p) for p in cols["phase"]], t0)
        if truth_t:
            send_record_columns(rec, "truth", _columns(truth_t, truth_r), t0)
        for name, (ts, rs) in control.items():
            send_record_columns(rec, f"control/{name}", _columns(ts, rs), t0)
        send_events(rec, np.asarray(ev_t, dtype=np.int64), ev_l, ev_m, t0)

    def _send_phases(self, t_ns: np.ndarray, phases: list[str], t0: int) -> None:
        assert self._rec is not None
        changes = [i for i, p in enumerate(phases) if p != (phases[i - 1] if i else self._last_phase)]
        self._last_phase = phases[-1]
        if changes:
            send_phase_changes(
                rec=self._rec, t_ns=t_ns[changes], phases=[phases[i] for i in changes], t0_ns=t0
            )
