"""The run log writer: the control thread enqueues, a writer thread serialises and writes MCAP.

Why this shape: encoding and writing a message costs microseconds, and a 1 kHz cycle logs about seven
messages, so nothing but an append may happen on the control thread. Every public method below is one
``collections.deque.append`` of a tuple (atomic in CPython, no lock, no I/O, no serialisation); the writer
thread wakes every few ms, drains the deque, encodes JSON, and writes. The deque is unbounded, so nothing is
dropped.

Why it is cheap on the writer thread too (it shares the GIL and the CPU with the control loop, and in lockstep
every µs it spends slows the whole run): JSON via orjson (``_dumps``, ``_frame_json``), and messages go into
chunks through ``rigctl.runlog.mcapfile.McapFile`` (one ``struct.pack`` per message) with zstd level 1 — about
2.5 µs of writer CPU per message in all, against ~14 µs with ``json.dumps`` and ``mcap.writer.Writer``
(``bench/bench_runlog.py``, ``writer_cpu_us_per_message``).

Crash safety: MCAP chunks are kept small and the writer flushes the chunk in progress every ``flush_s``
seconds (also in the middle of a drain that never runs dry, as in lockstep), so a SIGKILLed run leaves every chunk written up to about ``flush_s`` before the kill on disk;
``rigctl.runlog.reader.read_run`` reads such a truncated file.

Objects passed in (``can.Message``, record dicts) are owned by the log after the call: do not mutate them.
"""

from __future__ import annotations

import contextlib
import json
import math
import re
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Mapping
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import IO, TYPE_CHECKING, Any

import orjson

from rigctl.base.errors import RigctlError
from rigctl.runlog import schemas
from rigctl.runlog.mcapfile import COMPRESSIONS, McapFile

if TYPE_CHECKING:
    import can

    from rigctl.runlog.live import LiveView, RerunSpec

DEFAULT_CHUNK_SIZE = 128 * 1024
"""Uncompressed bytes per MCAP chunk: about 0.1 s of a 1 kHz run, so a kill loses little."""
DEFAULT_FLUSH_S = 0.5
"""Longest time a message waits in memory before it is on disk (the crash-safety window)."""
_POLL_S = 0.005
_HOLD_S = 0.002
"""Longest the writer works before it yields the GIL (realtime: the control thread never waits longer; lockstep:
long enough to keep up with a producer that always wants the GIL, whose slices are ``sys.getswitchinterval()``)."""
_INLINE_BATCH = 64
"""``threaded=False``: queued items written at once (at a ``state`` call): the encoder's code and tables stay
hot over a batch, while its records are still in the cache (~10 cycles)."""
_CHECK_EVERY = 64
"""Messages between looks at the clock (one look costs about what one message costs)."""

_FRAME = 0
_STATE = 1
_CONTROL = 2
_TRUTH = 3
_EVENT = 4
_META = 5

Record = Mapping[str, float | int | str | bool]


def default_log_path(log_dir: Path, manoeuvre_name: str, start_wall_ns: int) -> Path:
    """``<log_dir>/<UTC timestamp>-<manoeuvre name>.mcap``, e.g. ``logs/20250314T101502Z-brake-100kmh.mcap``.

    The name is made file-safe; if the file already exists (two runs in one second) ``-1``, ``-2``... is
    appended so a run never overwrites another.
    """
    stamp = datetime.fromtimestamp(start_wall_ns / 1e9, tz=UTC).strftime("%Y%m%dT%H%M%SZ")
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", manoeuvre_name).strip("_") or "run"
    path = Path(log_dir) / f"{stamp}-{safe}.mcap"
    n = 1
    while path.exists():
        path = Path(log_dir) / f"{stamp}-{safe}-{n}.mcap"
        n += 1
    return path


def encode_metadata_value(value: object) -> str:
    """Metadata values are strings in MCAP: strings stay as they are, anything else is written as JSON text.

    ``rigctl.runlog.reader.decode_metadata_value`` reverses it, so numbers in the summary keep their type.
    """
    if isinstance(value, str):
        return value
    return json.dumps(_plain(value), allow_nan=False) if _finite(value) else "null"


def _finite(value: object) -> bool:
    return not (isinstance(value, float) and not math.isfinite(value))


def _plain(value: object) -> object:
    """numpy scalars and other number-likes to plain Python numbers (json's ``default`` hook)."""
    if isinstance(value, bool | int | float | str) or value is None:
        return value
    item = getattr(value, "item", None)
    if callable(item):
        return item()
    if hasattr(value, "__float__"):
        return float(value)
    return str(value)


def _json_default(value: object) -> object:
    out = _plain(value)
    if out is value:
        raise TypeError(f"not JSON serialisable: {type(value).__name__}")
    return out


def _dumps(rec: Mapping[str, Any]) -> bytes:
    """JSON bytes of a record; NaN and ±inf (invalid JSON, which Foxglove rejects) become null.

    orjson (about 1 µs for a 25-field record, ten times faster than ``json.dumps``) writes NaN and ±inf as
    null itself, keeps the dict's key order, writes floats as their shortest round-trip form (the same value
    ``json`` writes) and hands numpy scalars to ``_json_default`` (``.item()``, as before). What it refuses
    (ints beyond 64 bits, non-string keys) goes through the stdlib path.
    """
    try:
        return _orjson_dumps(rec, default=_json_default)
    except orjson.JSONEncodeError:
        return _stdlib_dumps(rec)


def _stdlib_dumps(rec: Mapping[str, Any]) -> bytes:
    try:
        return json.dumps(rec, default=_json_default, allow_nan=False, separators=(",", ":")).encode()
    except ValueError:
        clean = {k: _finite_or_none(_plain(v)) for k, v in rec.items()}
        return json.dumps(clean, separators=(",", ":")).encode()


_orjson_dumps = orjson.dumps


def _frame_json(msg: can.Message, direction: str) -> bytes:
    """The ``rigctl.CanFrame`` JSON of one frame (field order as in the schema).

    The writer's hottest path (two thirds of the messages): one dict and one orjson call, about 1 µs. The id and
    dlc are passed as they are (a numpy int goes through ``_json_default``, giving the same number as ``int``);
    a NaN or infinite timestamp gives ``timestamp`` 0 and ``bus_timestamp_s`` null instead of failing.
    """
    stamp_s = msg.timestamp
    if stamp_s.__class__ is not float:
        stamp_s = float(stamp_s)
    try:
        bus_ns = round(stamp_s * 1e9)
    except (ValueError, OverflowError):  # a NaN or infinite bus timestamp: the time field falls back to 0
        bus_ns = 0
    if bus_ns < 0:
        bus_ns = 0
    return _orjson_dumps(
        {
            "timestamp": {"sec": bus_ns // 1_000_000_000, "nsec": bus_ns % 1_000_000_000},
            "bus_timestamp_s": stamp_s,
            "id": msg.arbitration_id,
            "extended": bool(msg.is_extended_id),
            "dlc": msg.dlc,
            "data": list(msg.data),
            "direction": direction,
            "error_frame": bool(msg.is_error_frame),
            "remote_frame": bool(msg.is_remote_frame),
        },
        default=_json_default,
    )


def _finite_or_none(value: object) -> object:
    return None if isinstance(value, float) and not math.isfinite(value) else value


def _time(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def versions_metadata() -> dict[str, str]:
    """The ``versions`` metadata record: rigctl and its main libraries, Python, and the git commit (if any)."""
    from importlib import metadata as md

    import rigctl

    out = {"rigctl": rigctl.__version__, "python": sys.version.split()[0]}
    for dist in ("numpy", "scipy", "python-can", "cantools", "mcap", "rerun-sdk", "pydantic"):
        with contextlib.suppress(md.PackageNotFoundError):
            out[dist] = md.version(dist)
    out.update(_git_info())
    return out


def _git_info() -> dict[str, str]:
    from rigctl.base.paths import project_root

    root = project_root()
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=5, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return {"git_commit": "unknown"}
    return {"git_commit": commit, "git_dirty": "true" if dirty else "false"}


class RunLog:
    """One run's MCAP file. A context manager; every public method except ``close`` is a cheap enqueue.

    Topics: ``/can/frames`` (raw frames, rx and tx), ``/rig/state`` (one per cycle), ``/control/<name>``,
    ``/sim/truth``, ``/events`` (``foxglove.Log``); plus metadata records. See ``docs/log-format.md``.
    With ``rerun`` set (and not ``off``), the writer thread also forwards state, control, truth and events to a
    live Rerun view (its own thread, batched ``send_columns``).

    ``threaded=False`` is for lockstep (simulated time, no deadline): no writer thread; a ``state`` call (one
    per control cycle) that finds ``_INLINE_BATCH`` items queued, and each ``event``, writes them in the
    caller's thread, flushing every ``flush_s`` as the thread would. Same file, same crash safety, and cheaper: the records are encoded while
    they are still in the control thread's cache, and there are no GIL hand-overs (a writer thread on the other
    core pays ~1.5–4 µs more per message in a lockstep run). The cycle then carries the writing, ~15–20 µs per
    simulated ms, which is why realtime runs keep the thread.
    """

    def __init__(
        self,
        path: Path,
        *,
        rerun: RerunSpec | None = None,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        flush_s: float = DEFAULT_FLUSH_S,
        compression: str = "zstd",
        threaded: bool = True,
    ) -> None:
        self.path = Path(path)
        self._flush_s = flush_s
        self._threaded = threaded
        self._queue: deque[tuple[Any, ...]] = deque()
        self._stop = threading.Event()
        self._closed = False
        self._error: BaseException | None = None
        self.messages_written = 0
        """Messages encoded and handed to the MCAP writer so far (written by the writer thread)."""
        self.states_flushed = 0
        """``/rig/state`` messages known to be on disk (as of the last flush): what a crash cannot lose."""
        self._states_written = 0
        self.max_queue_depth = 0
        self.writer_cpu_s = 0.0
        """CPU time spent encoding and writing (``time.thread_time``): the writer thread's, set when it ends
        (after ``close``); with ``threaded=False`` the caller's time inside the inline writes, kept up to date."""
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file: IO[bytes] = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise RigctlError(f"cannot create run log {self.path}: {exc}") from exc
        if compression not in COMPRESSIONS:
            self._file.close()
            raise RigctlError(f"run log compression {compression!r}: one of {', '.join(COMPRESSIONS)}")
        self._mcap = McapFile(self._file, chunk_size=chunk_size, compression=compression)
        import rigctl

        self._mcap.start(profile="", library=f"rigctl {rigctl.__version__}")
        self._file.flush()  # the magic and header on disk at once: even a run killed now leaves an MCAP file
        self._channels: dict[str, int] = {}
        self._seq: dict[int, int] = {}
        self._state_ch = 0
        self._truth_ch = 0
        self._control_channels: dict[str, int] = {}
        self._last_flush = time.monotonic()
        self._frames_ch = self._register(schemas.TOPIC_FRAMES, schemas.CAN_FRAME_SCHEMA)
        self._events_ch = self._register(schemas.TOPIC_EVENTS, schemas.FOXGLOVE_LOG_SCHEMA)
        self._live: LiveView | None = None
        if rerun is not None and rerun.mode != "off":
            from rigctl.runlog.live import LiveView

            self._live = LiveView(rerun, recording_name=self.path.stem)
        self._thread: threading.Thread | None = None
        self._inline_lock = threading.Lock()
        if threaded:
            self._thread = threading.Thread(target=self._run, name="rigctl-runlog", daemon=True)
            self._thread.start()

    # ---- the control thread's side: enqueue only -------------------------------------------------------
    def metadata(self, name: str, data: Mapping[str, object]) -> None:
        """A metadata record (``manoeuvre``, ``rig_config``, ``scenario``, ``calibration``, ``versions``,
        ``summary``). Non-string values are stored as JSON text (see ``encode_metadata_value``)."""
        self._queue.append((_META, name, data))

    def summary(self, data: Mapping[str, object]) -> None:
        """The run summary (what ``rigctl run --json`` prints) as metadata ``summary``; ``rigctl report``
        takes ``overruns`` and ``log`` from it."""
        self._queue.append((_META, "summary", data))

    def frame(self, log_time_ns: int, msg: can.Message, direction: str) -> None:
        """One CAN frame, ``direction`` ``"rx"`` or ``"tx"``."""
        self._queue.append((_FRAME, log_time_ns, msg, direction))

    def state(self, log_time_ns: int, rec: Record) -> None:
        """One ``/rig/state`` record (the schema is taken from the first record's keys and types).

        With ``threaded=False`` this is also where the cycle's queued messages are written (see ``RunLog``).
        """
        queue = self._queue
        queue.append((_STATE, log_time_ns, rec))
        if not self._threaded and len(queue) >= _INLINE_BATCH:
            self._write_inline()

    def control(self, log_time_ns: int, name: str, rec: Mapping[str, float]) -> None:
        """One record of controller internals on ``/control/<name>``."""
        self._queue.append((_CONTROL, log_time_ns, name, rec))

    def truth(self, log_time_ns: int, rec: Mapping[str, float | bool]) -> None:
        """One ``/sim/truth`` record (simulated plant only)."""
        self._queue.append((_TRUTH, log_time_ns, rec))

    def event(self, log_time_ns: int, level: str, text: str, name: str = "rigctl") -> None:
        """A log line on ``/events`` (``foxglove.Log``); ``level`` debug|info|warning|error|fatal.

        Events are rare, so this one also records the caller's file and line.
        """
        frame = sys._getframe(1)
        self._queue.append((_EVENT, log_time_ns, level, text, name, frame.f_code.co_filename, frame.f_lineno))
        if not self._threaded:
            self._write_inline()

    # ---- lifecycle ---------------------------------------------------------------------------------------
    def close(self) -> None:
        """Drain the queue, finish the file (summary section and indexes) and stop the live view."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        elif self._error is None:
            with self._inline_lock:  # wait for a write another thread may be doing
                pass
            self._write_inline()
        try:
            if self._error is None:
                self._mcap.finish()
        except Exception as exc:
            self._error = exc
        finally:
            self._file.close()
            if self._live is not None:
                self._live.close()
        if self._error is not None:
            raise RigctlError(f"run log {self.path}: writing failed: {self._error}") from self._error

    def __enter__(self) -> RunLog:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    @property
    def queue_depth(self) -> int:
        return len(self._queue)

    # ---- the writer thread -------------------------------------------------------------------------------
    def _register(self, topic: str, schema: Mapping[str, Any]) -> int:
        sid = self._mcap.register_schema(
            name=str(schema["title"]), encoding=schemas.SCHEMA_ENCODING, data=json.dumps(schema).encode()
        )
        cid = self._mcap.register_channel(
            topic=topic, message_encoding=schemas.MESSAGE_ENCODING, schema_id=sid
        )
        self._channels[topic] = cid
        self._seq[cid] = 0
        return cid

    def _record_channel(self, topic: str, title: str, description: str, first: Record) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            cid = self._register(topic, schemas.record_schema(title, description, first))
        return cid

    def _run(self) -> None:
        self._last_flush = time.monotonic()
        cpu0 = time.thread_time()
        try:
            while True:
                stopping = self._stop.is_set()
                depth = len(self._queue)
                if depth > self.max_queue_depth:
                    self.max_queue_depth = depth
                n = self._drain()
                self._maybe_flush()
                if stopping and not self._queue:
                    return
                if n == 0:
                    self._stop.wait(_POLL_S)
        except BaseException as exc:
            self._error = exc
        finally:
            self.writer_cpu_s = time.thread_time() - cpu0

    def _write_inline(self) -> None:
        """``threaded=False``: write what is queued now, in the caller's thread, and flush when it is time.

        A failure is kept for ``close`` to raise (as the writer thread does) and stops further writes, so a
        broken log never breaks the control loop.
        """
        if self._error is not None or not self._inline_lock.acquire(blocking=False):
            return  # another thread is writing: its drain takes what we queued (or the next cycle's does)
        try:
            depth = len(self._queue)
            if depth > self.max_queue_depth:
                self.max_queue_depth = depth
            cpu0 = time.thread_time()
            try:
                self._drain()
                self._maybe_flush()
            except Exception as exc:
                self._error = exc
            self.writer_cpu_s += time.thread_time() - cpu0
        finally:
            self._inline_lock.release()

    def _maybe_flush(self) -> None:
        now = time.monotonic()
        if now - self._last_flush >= self._flush_s:
            self._flush()
            self._last_flush = now

    def _flush(self) -> None:
        written = self._states_written
        self._mcap.flush()
        self.states_flushed = written

    def _drain(self) -> int:
        """Encode and write everything queued; return how many items were taken.

        The hot kinds (frames, state, control, truth) are handled inline with everything bound to locals: at
        ~7 messages per simulated ms, attribute look-ups and calls are a measurable share of the cost. Every
        ``_CHECK_EVERY`` items the thread checks the clock: after ``_HOLD_S`` of work it checks the flush timer
        (so even a queue that never runs dry is flushed every ``flush_s``) and yields the GIL (so the
        control thread never waits long for it).
        """
        queue = self._queue
        popleft = queue.popleft
        add = self._mcap.add_message
        seq = self._seq
        live = self._live
        frames_ch = self._frames_ch
        state_ch = self._state_ch
        truth_ch = self._truth_ch
        controls = self._control_channels
        clock = time.perf_counter
        frame_json = _frame_json
        dumps = _dumps
        held_from = clock()
        n = 0
        messages = 0
        states = 0
        countdown = _CHECK_EVERY
        try:
            while queue:
                item = popleft()
                n += 1
                kind = item[0]
                if kind == _FRAME:
                    t_ns = item[1]
                    cid = frames_ch
                    data = frame_json(item[2], item[3])
                elif kind == _STATE:
                    t_ns = item[1]
                    rec = item[2]
                    cid = state_ch or self._new_record_channel(_STATE, "", rec)
                    state_ch = cid
                    data = dumps(rec)
                    states += 1
                    if live is not None:
                        live.state(t_ns, rec)
                elif kind == _TRUTH:
                    t_ns = item[1]
                    rec = item[2]
                    cid = truth_ch or self._new_record_channel(_TRUTH, "", rec)
                    truth_ch = cid
                    data = dumps(rec)
                    if live is not None:
                        live.truth(t_ns, rec)
                elif kind == _CONTROL:
                    t_ns = item[1]
                    name = item[2]
                    rec = item[3]
                    cid = controls.get(name) or self._new_record_channel(_CONTROL, name, rec)
                    data = dumps(rec)
                    if live is not None:
                        live.control(t_ns, name, rec)
                else:
                    messages += self._handle_rare(item)
                    continue
                s = seq[cid]
                seq[cid] = s + 1
                add(cid, s, t_ns, t_ns, data)
                messages += 1
                countdown -= 1
                if not countdown:
                    countdown = _CHECK_EVERY
                    if clock() - held_from >= _HOLD_S:
                        self.messages_written += messages
                        self._states_written += states
                        messages = states = 0
                        self._maybe_flush()
                        time.sleep(0)  # let the control thread take the GIL
                        held_from = clock()
        finally:
            self.messages_written += messages
            self._states_written += states
        return n

    def _new_record_channel(self, kind: int, name: str, first: Record) -> int:
        """Register the record channel of ``kind`` (its schema from ``first``) and remember its id."""
        if kind == _STATE:
            self._state_ch = self._record_channel(
                schemas.TOPIC_STATE, schemas.STATE_TITLE, schemas.STATE_DESCRIPTION, first
            )
            return self._state_ch
        if kind == _TRUTH:
            self._truth_ch = self._record_channel(
                schemas.TOPIC_TRUTH, schemas.TRUTH_TITLE, schemas.TRUTH_DESCRIPTION, first
            )
            return self._truth_ch
        cid = self._record_channel(
            schemas.CONTROL_PREFIX + name,
            f"{schemas.CONTROL_TITLE}.{name}",
            schemas.CONTROL_DESCRIPTION,
            first,
        )
        self._control_channels[name] = cid
        return cid

    def _handle_rare(self, item: tuple[Any, ...]) -> int:
        """Events and metadata; returns the number of messages written (metadata records are not messages)."""
        kind = item[0]
        live = self._live
        if kind == _EVENT:
            _, t_ns, level, text, name, file, line = item
            level_no = schemas.LOG_LEVELS.get(str(level).lower(), 0)
            data = {
                "timestamp": _time(t_ns),
                "level": level_no,
                "message": text,
                "name": name,
                "file": file,
                "line": int(line),
            }
            cid = self._events_ch
            s = self._seq[cid]
            self._seq[cid] = s + 1
            self._mcap.add_message(cid, s, t_ns, t_ns, _dumps(data))
            if live is not None:
                live.event(t_ns, level_no, text)
            return 1
        if kind == _META:
            _, name, meta = item
            self._mcap.add_metadata(name, {str(k): encode_metadata_value(v) for k, v in meta.items()})
            if live is not None:
                live.metadata(name, meta)
            return 0
        raise RigctlError(f"run log: unknown queue item kind {kind!r}")
