"""The run log writer: the control thread enqueues; the encoding and writing happen elsewhere.

Why this shape: encoding and writing a message costs microseconds, and a 1 kHz cycle logs about seven
messages, so nothing but an append may happen on the control thread. Every public method below is one
``collections.deque.append`` of a tuple (atomic in CPython, no lock, no I/O, no serialisation). Who takes the
items off the deque, and where they are encoded (orjson JSON, ``McapFile`` chunks, zstd level 1: ~2.5 µs of
CPU per message), is the writer's *mode*:

- ``process=True`` (what ``rigctl run`` uses without a live view): a child process (``rigctl.runlog.child``)
  owns the file and does all the encoding, outside this process's GIL. Items go to it in batches, marshalled
  (~0.1 µs per item, frames flattened to tuples) over a pipe: from a feeder thread (``threaded=True``,
  realtime) or from the caller at a ``state`` call once ``_PROCESS_BATCH`` items are queued
  (``threaded=False``, lockstep: no thread hand-overs at all).
- ``threaded=True`` (default): a writer thread in this process drains the deque every few ms and encodes.
- ``threaded=False``: the caller's thread encodes at ``state`` calls (lockstep without a child).

Crash safety (every mode): MCAP chunks are small and the writer flushes the chunk in progress every
``flush_s`` seconds of wall time (also in the middle of a drain that never runs dry, as in lockstep; a child
also flushes when no batch comes); a feeder thread sends every few ms, an inline feeder every ``_PROCESS_BATCH`` items. So a SIGKILLed run
leaves every chunk written up to about ``flush_s`` before the kill on disk; a child whose parent dies sees
the pipe close, flushes what it has and exits. ``rigctl.runlog.reader.read_run`` reads such a truncated file.

Faults (disk full, a dead child): the first write error is kept (``RunLog.error``), ``on_error`` is called
once, and from then on items are dropped (counted in ``dropped``) so memory stays bounded; ``close`` raises
it as ``RigctlError`` unless ``close(raise_on_error=False)``. The deque is bounded too (``max_queue`` items):
a writer that falls behind drops new items rather than grow the process without limit. The control side is
never blocked or raised into by a logging problem.

Objects passed in (``can.Message``, record dicts) are owned by the log after the call: do not mutate them.
"""

from __future__ import annotations

import contextlib
import errno
import json
import logging
import marshal
import math
import operator
import os
import pickle
import re
import struct
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import IO, TYPE_CHECKING, Any

import orjson

from rigctl.base.errors import RigctlError
from rigctl.runlog import schemas
from rigctl.runlog.loghandler import EventHandler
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

_CALLER_DEPTH = 1 if __file__.endswith(".py") else 0
"""``RunLog.event``'s caller as ``sys._getframe`` counts it: compiled (``RIGCTL_MYPYC=1``), this module's
functions have no Python frame of their own, so the caller's frame is the innermost one."""

_FRAME = 0
_STATE = 1
_CONTROL = 2
_TRUTH = 3
_EVENT = 4
_META = 5
_ROW = 6
"""A ``/rig/state`` record as a tuple in the order declared by ``RunLog.state_fields`` (the lean path)."""
_FIELDS = 7
_FRAME_T = 8
"""A frame flattened for the pipe: (kind, log_time, (timestamp, id, extended, dlc, data, error, remote), direction)."""
_TRUTH_ROW = 9
"""A ``/sim/truth`` record as a tuple in the order declared by ``RunLog.truth_fields``."""
_TRUTH_FIELDS = 10
_CYCLE_FRAME = 11
"""A frame seen in the current control cycle (``RunLog.cycle_frame``): its log time is that of the cycle's next
``/rig/state`` row (one timestamp per cycle)."""
_CYCLE_FRAME_T = 12
"""``_CYCLE_FRAME`` flattened for the pipe (as ``_FRAME_T``, with the log time None)."""

DEFAULT_MAX_QUEUE = 200_000
"""Items the deque may hold (about 30 s of a 1 kHz run, ~40 MB) before new ones are dropped: a writer that
cannot keep up (a slow or full disk) must not grow the control process without limit."""
_PROCESS_BATCH = 512
"""``process=True, threaded=False``: queued items sent to the child at once (about 70 cycles)."""
DISK_FULL_AFTER_BYTES: int | None = None
"""Fault insertion for tests (simulated disk full): when set, a new log's file raises ``OSError(ENOSPC)`` once
this many bytes have been written to it. Read when a ``RunLog`` is created."""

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

    Nested values (the summary's ``loop`` and ``interlocks``) are JSON objects and arrays, recursively, never
    a Python repr; NaN and ±inf become null. ``rigctl.runlog.reader.decode_metadata_value`` reverses it, so
    numbers keep their type and objects come back as dicts.
    """
    if isinstance(value, str):
        return value
    return json.dumps(_jsonable(value), allow_nan=False)


def _jsonable(value: object) -> object:
    """A value as plain JSON data: mappings and sequences recursively, numpy scalars and arrays to numbers and
    lists, non-finite floats to None, anything else unknown to its ``str``."""
    if isinstance(value, str | bool | int) or value is None:
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [_jsonable(v) for v in value]
    tolist = getattr(value, "tolist", None)  # numpy scalars and arrays
    if callable(tolist):
        return _jsonable(tolist())
    if hasattr(value, "__float__"):
        return _jsonable(float(value))
    return str(value)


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
    # untyped reads: compiled (RIGCTL_MYPYC=1), a numpy int would fail can.Message's declared int
    m: Any = msg
    return _frame_fields_json(
        m.timestamp,
        m.arbitration_id,
        m.is_extended_id,
        m.dlc,
        m.data,
        direction,
        m.is_error_frame,
        m.is_remote_frame,
    )


def _frame_fields_json(
    stamp_s: Any,
    arb_id: Any,  # Any, not int/bool: a numpy scalar passes as it is (a compiled build checks declared types)
    extended: Any,
    dlc: Any,
    data: Any,
    direction: str,
    error: bool,
    remote: bool,
) -> bytes:
    """The one encoder of a ``rigctl.CanFrame`` record, for a ``can.Message`` and for a piped tuple alike."""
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
            "id": arb_id,
            "extended": bool(extended),
            "dlc": dlc,
            "data": list(data),
            "direction": direction,
            "error_frame": bool(error),
            "remote_frame": bool(remote),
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
    from rigctl.base.build import compiled_modules

    n_compiled = len(compiled_modules())
    out = {
        "rigctl": rigctl.__version__,
        "rigctl_build": f"mypyc ({n_compiled} modules)" if n_compiled else "python",
        "python": sys.version.split()[0],
    }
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


def _frame_json_t(item: tuple[Any, ...]) -> bytes:
    """``_frame_json`` of a frame flattened for the pipe (``_FRAME_T``, ``_CYCLE_FRAME_T``): the same bytes."""
    stamp_s, arb_id, extended, dlc, data, error, remote = item[2]
    return _frame_fields_json(stamp_s, arb_id, extended, dlc, data, item[3], error, remote)


_frame_fields = operator.attrgetter(
    "timestamp", "arbitration_id", "is_extended_id", "dlc", "data", "is_error_frame", "is_remote_frame"
)
"""A ``can.Message``'s logged fields as one tuple, in C (the payload's bytearray is owned by the log)."""


def _flatten(items: list[tuple[Any, ...]]) -> list[tuple[Any, ...]]:
    """Queued items as plain data for the pipe: frames (``can.Message``) become (kind, log time, fields tuple,
    direction); everything else is plain already."""
    fields = _frame_fields
    return [
        (_CYCLE_FRAME_T, None, fields(it[1]), it[2])
        if it[0] == _CYCLE_FRAME
        else (_FRAME_T, it[1], fields(it[2]), it[3])
        if it[0] == _FRAME
        else it
        for it in items
    ]


def _pack(items: list[Any]) -> bytes:
    """A batch for the pipe: ``marshal`` (~5x cheaper than pickle for tuples of numbers and strings; parent and
    child are the same interpreter), or pickle for what marshal refuses (numpy scalars in a metadata record)."""
    try:
        return b"M" + marshal.dumps(items)
    except ValueError:
        return b"P" + pickle.dumps(items, protocol=5)


def unpack(payload: bytes) -> Any:
    """The inverse of ``_pack`` (the child's side)."""
    if payload[:1] == b"M":
        return marshal.loads(payload[1:])
    return pickle.loads(payload[1:])


class _DiskFullFile:
    """A binary file that raises ``OSError(ENOSPC)`` once ``limit`` bytes were written (``DISK_FULL_AFTER_BYTES``)."""

    def __init__(self, f: IO[bytes], limit: int) -> None:
        self._f = f
        self._left = limit

    def write(self, data: bytes | bytearray | memoryview) -> int:
        n = len(data)
        if n > self._left:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self._left -= n
        return self._f.write(data)

    def tell(self) -> int:
        return self._f.tell()

    def flush(self) -> None:
        self._f.flush()

    def close(self) -> None:
        self._f.close()


def _open_log_file(path: Path) -> IO[bytes]:
    """Create (or truncate) the run log without following a symbolic link at its name: a link there, dangling
    or not, would make rigctl write wherever it points (``O_NOFOLLOW``; the error names the path)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.is_symlink():
            raise OSError(errno.ELOOP, "the path is a symbolic link (not followed)")
        flags = (
            os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
        )
        fd = os.open(path, flags, 0o644)
        f: IO[bytes] = os.fdopen(fd, "wb")
    except OSError as exc:
        raise RigctlError(f"cannot create run log {path}: {exc}") from exc
    return f


class _Encoder:
    """Encodes queued items into one MCAP file: what the writer thread, the inline writer and the child share.

    Not thread-safe: one thread drains at a time. After the first error (kept in ``error``) it drains and
    discards, counting ``dropped``, so whatever feeds it never piles up.
    """

    def __init__(
        self,
        file: IO[bytes],
        *,
        chunk_size: int,
        compression: str,
        flush_s: float,
        library: str,
        live: LiveView | None = None,
        yield_gil: bool = False,
        on_flush: Callable[[int], None] | None = None,
    ) -> None:
        self.file = file
        self.flush_s = flush_s
        self.live = live
        self.yield_gil = yield_gil
        self.on_flush = on_flush
        self.error: BaseException | None = None
        self.dropped = 0
        self.messages_written = 0
        self.states_written = 0
        self.states_flushed = 0
        self.mcap = McapFile(file, chunk_size=chunk_size, compression=compression)
        self.channels: dict[str, int] = {}
        self.seq: dict[int, int] = {}
        self.state_ch = 0
        self.truth_ch = 0
        self.control_channels: dict[str, int] = {}
        self.state_fields: tuple[str, ...] = ()
        self.truth_fields: tuple[str, ...] = ()
        self.pending_frames: list[tuple[Any, ...]] = []
        """This cycle's frames (``_CYCLE_FRAME``), written with the log time of the cycle's state row."""
        self.last_row_ns = 0
        self.last_flush = time.monotonic()
        self.mcap.start(profile="", library=library)
        file.flush()  # the magic and header on disk at once: even a run killed now leaves an MCAP file
        self.frames_ch = self._register(schemas.TOPIC_FRAMES, schemas.CAN_FRAME_SCHEMA)
        self.events_ch = self._register(schemas.TOPIC_EVENTS, schemas.FOXGLOVE_LOG_SCHEMA)

    # ---- channels --------------------------------------------------------------------------------------
    def _register(self, topic: str, schema: Mapping[str, Any]) -> int:
        sid = self.mcap.register_schema(
            name=str(schema["title"]), encoding=schemas.SCHEMA_ENCODING, data=json.dumps(schema).encode()
        )
        cid = self.mcap.register_channel(
            topic=topic, message_encoding=schemas.MESSAGE_ENCODING, schema_id=sid
        )
        self.channels[topic] = cid
        self.seq[cid] = 0
        return cid

    def _record_channel(self, topic: str, title: str, description: str, first: Record) -> int:
        cid = self.channels.get(topic)
        if cid is None:
            cid = self._register(topic, schemas.record_schema(title, description, first))
        return cid

    def _new_record_channel(self, kind: int, name: str, first: Record) -> int:
        """Register the record channel of ``kind`` (its schema from ``first``) and remember its id."""
        if kind == _STATE:
            self.state_ch = self._record_channel(
                schemas.TOPIC_STATE, schemas.STATE_TITLE, schemas.STATE_DESCRIPTION, first
            )
            return self.state_ch
        if kind == _TRUTH:
            self.truth_ch = self._record_channel(
                schemas.TOPIC_TRUTH, schemas.TRUTH_TITLE, schemas.TRUTH_DESCRIPTION, first
            )
            return self.truth_ch
        cid = self._record_channel(
            schemas.CONTROL_PREFIX + name,
            f"{schemas.CONTROL_TITLE}.{name}",
            schemas.CONTROL_DESCRIPTION,
            first,
        )
        self.control_channels[name] = cid
        return cid

    # ---- draining ----------------------------------------------------------------------------------------
    def drain(self, queue: deque[tuple[Any, ...]]) -> int:
        """Encode and write everything queued (or discard it after an error); return how many items were taken."""
        if self.error is not None:
            n = len(queue)
            queue.clear()
            self.dropped += n
            return n
        try:
            n = self._drain(queue)
            self.maybe_flush()
        except Exception as exc:
            self.error = exc
            n = len(queue)
            queue.clear()
            self.dropped += n
        return n

    def _drain(self, queue: deque[tuple[Any, ...]]) -> int:
        """The hot loop. The hot kinds (frames, state, control, truth) are handled inline with everything bound
        to locals: at ~7 messages per simulated ms, attribute look-ups and calls are a measurable share of the
        cost. Every ``_CHECK_EVERY`` items the clock is read: after ``_HOLD_S`` of work the flush timer is
        checked (so even a queue that never runs dry is flushed every ``flush_s``) and, in a writer thread, the
        GIL is yielded (so the control thread never waits long for it)."""
        popleft = queue.popleft
        add = self.mcap.add_message
        seq = self.seq
        live = self.live
        frames_ch = self.frames_ch
        state_ch = self.state_ch
        truth_ch = self.truth_ch
        controls = self.control_channels
        state_fields = self.state_fields
        truth_fields = self.truth_fields
        pending = self.pending_frames
        clock = time.perf_counter
        frame_json = _frame_json
        frame_json_t = _frame_json_t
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
                if kind == _FRAME_T:
                    t_ns = item[1]
                    cid = frames_ch
                    data = frame_json_t(item)
                elif kind in (_CYCLE_FRAME, _CYCLE_FRAME_T):
                    pending.append(item)
                    continue
                elif kind in (_ROW, _STATE):
                    t_ns = item[1]
                    if pending:
                        messages += self._write_pending(t_ns)
                    self.last_row_ns = t_ns
                    rec = item[2] if kind == _STATE else dict(zip(state_fields, item[2], strict=True))
                    cid = state_ch or self._new_record_channel(_STATE, "", rec)
                    state_ch = cid
                    data = dumps(rec)
                    states += 1
                    if live is not None:
                        live.state(t_ns, rec)
                elif kind == _FRAME:
                    t_ns = item[1]
                    cid = frames_ch
                    data = frame_json(item[2], item[3])
                elif kind in (_TRUTH, _TRUTH_ROW):
                    t_ns = item[1]
                    rec = item[2] if kind == _TRUTH else dict(zip(truth_fields, item[2], strict=True))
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
                    if kind == _FIELDS:
                        state_fields = self.state_fields = tuple(item[1])
                    elif kind == _TRUTH_FIELDS:
                        truth_fields = self.truth_fields = tuple(item[1])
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
                        self.states_written += states
                        messages = states = 0
                        self.maybe_flush()
                        if self.yield_gil:
                            time.sleep(0)  # let the control thread take the GIL
                        held_from = clock()
        finally:
            self.messages_written += messages
            self.states_written += states
        return n

    def _write_pending(self, t_ns: int) -> int:
        """Write this cycle's frames with the cycle's log time; returns how many."""
        pending = self.pending_frames
        add = self.mcap.add_message
        seq = self.seq
        cid = self.frames_ch
        for item in pending:
            if item[0] == _CYCLE_FRAME:
                data = _frame_json(item[1], item[2])
            else:
                data = _frame_json_t(item)
            s = seq[cid]
            seq[cid] = s + 1
            add(cid, s, t_ns, t_ns, data)
        n = len(pending)
        pending.clear()
        return n

    def _write_leftover_frames(self) -> None:
        """Frames after the last state row (the run's final command): stamped with the last row's time."""
        if self.pending_frames:
            self.messages_written += self._write_pending(self.last_row_ns)

    def _handle_rare(self, item: tuple[Any, ...]) -> int:
        """Events and metadata; returns the number of messages written (metadata records are not messages)."""
        kind = item[0]
        live = self.live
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
            cid = self.events_ch
            s = self.seq[cid]
            self.seq[cid] = s + 1
            self.mcap.add_message(cid, s, t_ns, t_ns, _dumps(data))
            if live is not None:
                live.event(t_ns, level_no, text)
            return 1
        if kind == _META:
            _, name, meta = item
            self.mcap.add_metadata(name, {str(k): encode_metadata_value(v) for k, v in meta.items()})
            if live is not None:
                live.metadata(name, meta)
            return 0
        raise RigctlError(f"run log: unknown queue item kind {kind!r}")

    # ---- flushing and the end ---------------------------------------------------------------------------
    def maybe_flush(self) -> None:
        now = time.monotonic()
        if now - self.last_flush >= self.flush_s:
            self.flush()
            self.last_flush = now

    def flush(self) -> None:
        written = self.states_written
        self.mcap.flush()
        self.states_flushed = written
        if self.on_flush is not None:
            self.on_flush(written)

    def finish(self) -> None:
        """Write the summary section and footer (unless writing already failed), then close the file."""
        try:
            if self.error is None:
                self._write_leftover_frames()
                self.mcap.finish()
        except Exception as exc:
            self.error = exc
        finally:
            with contextlib.suppress(OSError):
                self.file.close()

    def abandon(self) -> None:
        """The feeder is gone (killed): put what is complete on disk and close, without a footer."""
        try:
            if self.error is None:
                self._write_leftover_frames()
                self.flush()
        except Exception as exc:
            self.error = exc
        finally:
            with contextlib.suppress(OSError):
                self.file.close()


def _error_text(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        return f"[Errno {exc.errno}] {exc.strerror}" if exc.errno else exc.strerror
    return str(exc) or type(exc).__name__


class RunLog:
    """One run's MCAP file. A context manager; every public method except ``close`` is a cheap enqueue.

    Topics: ``/can/frames`` (raw frames, rx and tx), ``/rig/state`` (one per cycle), ``/control/<name>``,
    ``/sim/truth``, ``/events`` (``foxglove.Log``); plus metadata records. See ``docs/log-format.md``.

    Modes (see the module docstring): ``process=True`` encodes in a child process (fed by a thread, or inline
    with ``threaded=False``); otherwise a writer thread (``threaded=True``) or the caller (``threaded=False``)
    encodes in this process. With ``rerun`` set (and not ``off``) the encoder also forwards state, control,
    truth and events to a live Rerun view, which lives in this process: ``process`` is then ignored.

    ``threaded=False`` is for lockstep (simulated time, no deadline): a ``state`` call (one per control cycle)
    that finds a batch queued, and each ``event``, writes (or sends) it in the caller's thread, flushing every
    ``flush_s`` as a thread would; the records are handled while still in the control thread's cache and
    there are no GIL hand-overs.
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
        process: bool = False,
        max_queue: int = DEFAULT_MAX_QUEUE,
        on_error: Callable[[str], None] | None = None,
    ) -> None:
        self.path = Path(path)
        self._flush_s = flush_s
        self._threaded = threaded
        self._max_queue = max_queue
        self.on_error = on_error
        """Called once, from whichever thread notices, with the text of the first write error."""
        self._queue: deque[tuple[Any, ...]] = deque()
        self._stop = threading.Event()
        self._closed = False
        self._error: BaseException | None = None
        self._error_reported = False
        self._dropped_here = 0
        self._child_dropped = 0
        self.messages_written = 0
        """Messages encoded and handed to the MCAP writer so far (known to this process)."""
        self.states_flushed = 0
        """``/rig/state`` messages known to be on disk (as of the last flush): what a crash cannot lose."""
        self.max_queue_depth = 0
        self.writer_cpu_s = 0.0
        """CPU time spent encoding and writing: the writer thread's (``time.thread_time``) or the child's
        (``time.process_time``), set when it ends (after ``close``); with ``threaded=False`` and no child the
        caller's time inside the inline writes, kept up to date."""
        self.feeder_cpu_s = 0.0
        """``process=True``: this process's CPU time spent flattening, pickling and sending batches."""
        if compression not in COMPRESSIONS:
            raise RigctlError(f"run log compression {compression!r}: one of {', '.join(COMPRESSIONS)}")
        import rigctl

        library = f"rigctl {rigctl.__version__}"
        self._live: LiveView | None = None
        if rerun is not None and rerun.mode != "off":
            from rigctl.runlog.live import LiveView

            self._live = LiveView(rerun, recording_name=self.path.stem)
            process = False
        self.process = process
        self._batch_n = _PROCESS_BATCH if process else _INLINE_BATCH
        """``threaded=False``: queued items written (or sent) at once, at a ``state`` call."""
        self._enc: _Encoder | None = None
        self._child: subprocess.Popen[bytes] | None = None
        self._pipe_fd = -1
        self._status_thread: threading.Thread | None = None
        self._last_send = time.monotonic()
        self._log_handler: EventHandler | None = None
        file = _open_log_file(self.path)
        try:
            if process:
                self._start_child(file, chunk_size=chunk_size, compression=compression, library=library)
            else:
                limit = DISK_FULL_AFTER_BYTES
                stream: IO[bytes] = file if limit is None else _DiskFullFile(file, limit)  # type: ignore[assignment]
                self._enc = _Encoder(
                    stream,
                    chunk_size=chunk_size,
                    compression=compression,
                    flush_s=flush_s,
                    library=library,
                    live=self._live,
                    yield_gil=threaded,
                    on_flush=self._on_flush,
                )
        except OSError as exc:
            file.close()
            raise RigctlError(f"cannot write run log {self.path}: {exc}") from exc
        self._writer_thread: threading.Thread | None = None
        self._inline_lock = threading.Lock()
        if threaded:
            target = self._feed if process else self._run
            self._writer_thread = threading.Thread(target=target, name="rigctl-runlog", daemon=True)
            self._writer_thread.start()

    # ---- the control thread's side: enqueue only -------------------------------------------------------
    def metadata(self, name: str, data: Mapping[str, object]) -> None:
        """A metadata record (``manoeuvre``, ``rig_config``, ``scenario``, ``calibration``, ``versions``,
        ``summary``). Non-string values are stored as JSON text (see ``encode_metadata_value``)."""
        self._put((_META, name, data))

    def summary(self, data: Mapping[str, object]) -> None:
        """The run summary (what ``rigctl run --json`` prints) as metadata ``summary``; ``rigctl report``
        takes ``overruns`` and ``log`` from it."""
        self._put((_META, "summary", data))

    def frame(self, log_time_ns: int, msg: can.Message, direction: str) -> None:
        """One CAN frame, ``direction`` ``"rx"`` or ``"tx"``."""
        queue = self._queue
        if len(queue) < self._max_queue:
            queue.append((_FRAME, log_time_ns, msg, direction))
        else:
            self._overflow()

    def cycle_frame(self, msg: can.Message, direction: str) -> None:
        """One CAN frame seen in the current control cycle: logged with the time of the cycle's next
        ``/rig/state`` record (``state_row``/``state``), so a frame costs the caller no clock reading. A frame
        tap (``RigHardware(on_frame=log.cycle_frame)``)."""
        queue = self._queue
        if len(queue) < self._max_queue:
            queue.append((_CYCLE_FRAME, msg, direction))
        else:
            self._overflow()

    def state(self, log_time_ns: int, rec: Record) -> None:
        """One ``/rig/state`` record (the schema is taken from the first record's keys and types).

        With ``threaded=False`` this is also where the cycle's queued messages are written (see ``RunLog``).
        """
        queue = self._queue
        if len(queue) < self._max_queue:
            queue.append((_STATE, log_time_ns, rec))
        else:
            self._overflow()
        if not self._threaded and len(queue) >= self._batch_n:
            self._write_inline()

    def state_fields(self, fields: Sequence[str]) -> None:
        """Declare the field names of the tuples that ``state_row`` takes (once, before the first row)."""
        self._put((_FIELDS, tuple(fields)))

    def state_row(self, log_time_ns: int, row: tuple[Any, ...]) -> None:
        """One ``/rig/state`` record as a tuple in ``state_fields`` order: the same message as ``state`` with
        the dict built by the encoder (off the control thread), not by the caller."""
        queue = self._queue
        if len(queue) < self._max_queue:
            queue.append((_ROW, log_time_ns, row))
        else:
            self._overflow()
        if not self._threaded and len(queue) >= self._batch_n:
            self._write_inline()

    def control(self, log_time_ns: int, name: str, rec: Mapping[str, float]) -> None:
        """One record of controller internals on ``/control/<name>``."""
        queue = self._queue
        if len(queue) < self._max_queue:
            queue.append((_CONTROL, log_time_ns, name, rec))
        else:
            self._overflow()

    def truth(self, log_time_ns: int, rec: Mapping[str, float | bool]) -> None:
        """One ``/sim/truth`` record (simulated plant only)."""
        queue = self._queue
        if len(queue) < self._max_queue:
            queue.append((_TRUTH, log_time_ns, rec))
        else:
            self._overflow()

    def truth_fields(self, fields: Sequence[str]) -> None:
        """Declare the field names of the tuples that ``truth_row`` takes."""
        self._put((_TRUTH_FIELDS, tuple(fields)))

    def truth_row(self, log_time_ns: int, row: tuple[Any, ...]) -> None:
        """One ``/sim/truth`` record as a tuple in ``truth_fields`` order (see ``state_row``)."""
        queue = self._queue
        if len(queue) < self._max_queue:
            queue.append((_TRUTH_ROW, log_time_ns, row))
        else:
            self._overflow()

    def event(self, log_time_ns: int, level: str, text: str, name: str = "rigctl") -> None:
        """A log line on ``/events`` (``foxglove.Log``); ``level`` debug|info|warning|error|fatal.

        Events are rare, so this one also records the caller's file and line.
        """
        frame = sys._getframe(_CALLER_DEPTH)
        self._event_at(log_time_ns, level, text, name, frame.f_code.co_filename, frame.f_lineno)

    def _event_at(self, log_time_ns: int, level: str, text: str, name: str, file: str, line: int) -> None:
        self._put((_EVENT, log_time_ns, level, text, name, file, line))
        if not self._threaded:
            self._write_inline()

    def capture_logging(self, now_ns: Callable[[], int] | None = None, level: int = logging.NOTSET) -> None:
        """Send Python ``logging`` records (python-can's included) to ``/events`` until ``close``.

        A handler on the root logger: records pass the loggers' own levels first (WARNING by default, as for
        the console), ``name`` is the logger's name, ``file``/``line`` where the record was made. ``now_ns``
        gives the log time (the run's clock mapped to the epoch; default the wall clock)."""
        if self._log_handler is None:
            self._log_handler = EventHandler(self, now_ns or time.time_ns, level)
            logging.getLogger().addHandler(self._log_handler)

    def _put(self, item: tuple[Any, ...]) -> None:
        queue = self._queue
        if len(queue) < self._max_queue:
            queue.append(item)
        else:
            self._overflow()

    def _overflow(self) -> None:
        self._dropped_here += 1
        if self._error is None:
            self._set_error(RigctlError(f"log queue full ({self._max_queue} items): the writer fell behind"))

    # ---- state ---------------------------------------------------------------------------------------------
    @property
    def error(self) -> str | None:
        """The first write error (e.g. ``[Errno 28] No space left on device``), or None while all is well."""
        err = self._error
        if err is None and self._enc is not None and self._enc.error is not None:
            self._set_error(self._enc.error)
            err = self._error
        return None if err is None else _error_text(err)

    @property
    def dropped(self) -> int:
        """Items not written because of an error or a full queue."""
        return self._dropped_here + (self._enc.dropped if self._enc is not None else self._child_dropped)

    def _set_error(self, exc: BaseException) -> None:
        if self._error is None:
            self._error = exc
        if not self._error_reported:
            self._error_reported = True
            if self.on_error is not None:
                with contextlib.suppress(Exception):
                    self.on_error(_error_text(self._error))

    def _on_flush(self, states: int) -> None:
        self.states_flushed = states

    # ---- lifecycle ---------------------------------------------------------------------------------------
    def close(self, *, raise_on_error: bool = True) -> None:
        """Drain the queue, finish the file (summary section and indexes) and stop the live view.

        A write error during the run is raised here as ``RigctlError`` (``raise_on_error``), or only kept in
        ``error``."""
        if self._closed:
            if raise_on_error and self.error is not None:
                raise RigctlError(f"run log {self.path}: writing failed: {self.error}") from self._error
            return
        self._closed = True
        if self._log_handler is not None:
            logging.getLogger().removeHandler(self._log_handler)
        self._stop.set()
        if self._writer_thread is not None:
            self._writer_thread.join()
        try:
            if self.process:
                self._close_child()
            else:
                assert self._enc is not None
                if not self._threaded:
                    with self._inline_lock:  # wait for a write another thread may be doing
                        pass
                    self._write_inline()
                self._enc.finish()
                self.messages_written = self._enc.messages_written
                self.states_flushed = self._enc.states_flushed
                if self._enc.error is not None:
                    self._set_error(self._enc.error)
        finally:
            if self._live is not None:
                self._live.close()
        if raise_on_error and self._error is not None:
            raise RigctlError(f"run log {self.path}: writing failed: {self.error}") from self._error

    def __enter__(self) -> RunLog:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    @property
    def queue_depth(self) -> int:
        return len(self._queue)

    # ---- in-process writing --------------------------------------------------------------------------------
    def _run(self) -> None:
        enc = self._enc
        assert enc is not None
        enc.last_flush = time.monotonic()
        cpu0 = time.thread_time()
        try:
            while True:
                stopping = self._stop.is_set()
                depth = len(self._queue)
                if depth > self.max_queue_depth:
                    self.max_queue_depth = depth
                n = enc.drain(self._queue)
                self.messages_written = enc.messages_written
                if enc.error is not None:
                    self._set_error(enc.error)
                if stopping and not self._queue:
                    return
                if n == 0:
                    self._stop.wait(_POLL_S)
                    if enc.error is None:
                        try:
                            enc.maybe_flush()
                        except Exception as exc:
                            enc.error = exc
        finally:
            self.writer_cpu_s = time.thread_time() - cpu0

    def _write_inline(self) -> None:
        """``threaded=False``: write (or send to the child) what is queued now, in the caller's thread.

        A failure is kept (``error``; ``close`` raises it) and later items are dropped, so a broken log never
        breaks the control loop.
        """
        if not self._inline_lock.acquire(blocking=False):
            return  # another thread is writing: its drain takes what we queued (or the next cycle's does)
        try:
            depth = len(self._queue)
            if depth > self.max_queue_depth:
                self.max_queue_depth = depth
            if self.process:
                self._send()
                return
            enc = self._enc
            assert enc is not None
            cpu0 = time.thread_time()
            enc.drain(self._queue)
            self.writer_cpu_s += time.thread_time() - cpu0
            self.messages_written = enc.messages_written
            if enc.error is not None:
                self._set_error(enc.error)
        finally:
            self._inline_lock.release()

    # ---- the child process -----------------------------------------------------------------------------
    def _start_child(self, file: IO[bytes], *, chunk_size: int, compression: str, library: str) -> None:
        fd = file.fileno()
        env = dict(os.environ)
        src = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        self._child = subprocess.Popen(
            [sys.executable, "-m", "rigctl.runlog.child"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            pass_fds=(fd,),
            start_new_session=True,  # the operator's Ctrl-C goes to rigctl, which then closes the log
            env=env,
        )
        file.close()  # the child has its own descriptor
        assert self._child.stdin is not None and self._child.stdout is not None
        self._pipe_fd = self._child.stdin.fileno()
        with contextlib.suppress(OSError, AttributeError):
            import fcntl

            fcntl.fcntl(self._pipe_fd, 1031, 1 << 20)  # F_SETPIPE_SZ: 1 MiB, a lockstep burst never blocks
        config = {
            "fd": fd,
            "chunk_size": chunk_size,
            "compression": compression,
            "flush_s": self._flush_s,
            "library": library,
            "disk_full_after_bytes": DISK_FULL_AFTER_BYTES,
        }
        self._write_message(_pack([config]))
        self._status_thread = threading.Thread(
            target=self._read_status, name="rigctl-runlog-status", daemon=True
        )
        self._status_thread.start()

    def _write_message(self, payload: bytes) -> None:
        data = memoryview(struct.pack("<I", len(payload)) + payload)
        fd = self._pipe_fd
        while data:
            n = os.write(fd, data)
            data = data[n:]

    def _send(self) -> None:
        """Flatten, pickle and send what is queued to the child (or drop it after an error)."""
        queue = self._queue
        self._last_send = time.monotonic()
        if not queue:
            return
        cpu0 = time.thread_time()
        n = len(queue)
        popleft = queue.popleft
        items = [popleft() for _ in range(n)]
        if self._error is not None:
            self._dropped_here += n
            return
        try:
            self._write_message(_pack(_flatten(items)))
        except (OSError, pickle.PicklingError, TypeError, AttributeError) as exc:
            self._dropped_here += n
            self._set_error(
                exc if isinstance(exc, OSError) else RigctlError(f"run log item not sendable: {exc}")
            )
        finally:
            self.feeder_cpu_s += time.thread_time() - cpu0

    def _feed(self) -> None:
        """``process=True, threaded=True``: send the queue to the child every few ms."""
        while True:
            stopping = self._stop.is_set()
            depth = len(self._queue)
            if depth > self.max_queue_depth:
                self.max_queue_depth = depth
            self._send()
            if stopping and not self._queue:
                return
            self._stop.wait(_POLL_S)

    def _read_status(self) -> None:
        """The child's status lines: ``flushed N``, ``error TEXT``, ``done MESSAGES CPU_S DROPPED``."""
        child = self._child
        assert child is not None and child.stdout is not None
        for raw in child.stdout:
            word, _, rest = raw.decode(errors="replace").rstrip("\n").partition(" ")
            if word == "flushed":
                self.states_flushed = int(rest)
            elif word == "written":
                self.messages_written = int(rest)
            elif word == "error":
                self._set_error(OSError(rest) if rest.startswith("[Errno") else RigctlError(rest))
            elif word == "done":
                messages, cpu_s, dropped = rest.split()
                self.messages_written = int(messages)
                self.writer_cpu_s = float(cpu_s)
                self._child_dropped = int(dropped)

    def _close_child(self) -> None:
        child = self._child
        assert child is not None
        with self._inline_lock:
            self._send()
        try:
            self._write_message(b"")  # an empty message: close the file properly
            assert child.stdin is not None
            child.stdin.close()
        except OSError as exc:
            self._set_error(exc)
        child.wait()
        if self._status_thread is not None:
            self._status_thread.join()
        if child.returncode != 0 and self._error is None:
            self._set_error(RigctlError(f"run log writer process exited with {child.returncode}"))
