"""Read a run log back into numpy columns, streaming, including a file cut short by a crash.

Why a hand-rolled record walker instead of python mcap's readers: the seeking reader relies on the summary
section, which a SIGKILLed run never wrote, and then yields nothing; the stream reader builds a Python object
per record (~2 µs per message, most of ``rigctl report``'s time on a big log) and its caller kept every
message's bytes until the end (memory ~30× the file). Here the file is walked record by record (a killed
run's file stops cleanly at the first incomplete record: everything in complete chunks is read); each chunk
is decompressed, its messages of the wanted topics are decoded in one ``orjson`` call per chunk and turned
into numpy arrays at once, so memory is the columns themselves (~0.6× the file for ``/rig/state`` and
``/sim/truth``; less with ``fields``) plus one chunk. ``/can/frames`` (most of a log) is decoded only when
``Run.frames`` is first read, by a second pass over the file.
"""

from __future__ import annotations

import hashlib
import json
import math
import struct
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import orjson

from rigctl.base.errors import RigctlError
from rigctl.runlog import schemas

Columns = dict[str, np.ndarray]


@dataclass(frozen=True, slots=True)
class Event:
    log_time_ns: int
    level: int
    """foxglove.LogLevel: 1 debug, 2 info, 3 warning, 4 error, 5 fatal."""
    message: str
    name: str


@dataclass(frozen=True, slots=True)
class Frames:
    """Every CAN frame of the run as columns (``data`` is a list of ``bytes``)."""

    log_time_ns: np.ndarray
    bus_timestamp_s: np.ndarray
    arbitration_id: np.ndarray
    extended: np.ndarray
    dlc: np.ndarray
    direction: np.ndarray
    data: list[bytes]

    def __len__(self) -> int:
        return len(self.data)


@dataclass(slots=True)
class Run:
    """One run log, as read. Record channels are columns: ``state["roller_speed_mps"]`` is a float array,
    ``state["phase"]`` a str array, booleans are bool arrays; each also has ``log_time_ns``.

    ``frames`` is read from the file when first used (a second pass that decodes ``/can/frames`` only)."""

    path: Path
    metadata: dict[str, dict[str, str]]
    state: Columns
    control: dict[str, Columns]
    truth: Columns
    events: list[Event]
    summary: dict[str, Any]
    """The run summary the runner wrote (metadata ``summary``), values decoded; empty if there is none."""
    truncated: bool
    """True when the file ends before the MCAP footer (the run was killed)."""
    schemas: dict[str, str] = field(default_factory=dict)
    """Topic → schema name, for every channel in the file."""
    _frames: Frames | None = None

    @property
    def frames(self) -> Frames:
        if self._frames is None:
            self._frames = read_frames(self.path)
        return self._frames

    @property
    def start_ns(self) -> int:
        """The earliest ``log_time`` of any message, or 0 for an empty log."""
        firsts = [int(c["log_time_ns"][0]) for c in [self.state, self.truth, *self.control.values()] if _n(c)]
        if len(self.frames):
            firsts.append(int(self.frames.log_time_ns[0]))
        firsts.extend(e.log_time_ns for e in self.events[:1])
        return min(firsts) if firsts else 0

    def total_normal_force_n(self) -> float | None:
        """The wheelset's total normal force (both wheels), from what the log holds, or None.

        In order: ``/rig/state`` ``normal_force_n`` (total, if the runner logs it); twice ``/sim/truth``
        ``normal_force_n`` (the plant's truth is per wheel); the braked mass ``mass_kg`` of the ``run``,
        ``manoeuvre`` or ``summary`` metadata times standard gravity.
        """
        for cols, factor in ((self.state, 1.0), (self.truth, 2.0)):
            if "normal_force_n" in cols and len(cols["normal_force_n"]):
                value = float(np.nanmedian(cols["normal_force_n"])) * factor
                if math.isfinite(value) and value > 0:
                    return value
        for name in ("run", "manoeuvre", "summary"):
            text = self.metadata.get(name, {}).get("mass_kg")
            mass = decode_metadata_value(text) if text is not None else None
            if isinstance(mass, int | float) and not isinstance(mass, bool) and mass > 0:
                return float(mass) * STANDARD_GRAVITY_MPS2
        return None


STANDARD_GRAVITY_MPS2 = 9.80665


def _n(cols: Columns) -> int:
    return len(cols.get("log_time_ns", ()))


def decode_metadata_value(text: str) -> Any:
    """Inverse of ``writer.encode_metadata_value``: JSON numbers, booleans, null, lists and objects come back
    typed; anything else is the string itself."""
    try:
        value = json.loads(text)
    except (ValueError, TypeError):
        return text
    if isinstance(value, str):
        return text  # a JSON string literal was written as a plain string: keep the text as it is
    return value


# ---- columns --------------------------------------------------------------------------------------------------
_NONE = 0
_BOOL = 1
_FLOAT = 2
_STR = 3


def _kind(sample: object) -> int:
    if sample is None:
        return _NONE
    if isinstance(sample, bool):
        return _BOOL
    if isinstance(sample, int | float):
        return _FLOAT
    return _STR


def _array(values: list[Any], kind: int) -> np.ndarray:
    """One batch of a column's values as the array of ``kind`` (null → NaN, False or "")."""
    if kind == _FLOAT:
        try:
            return np.array(values, dtype=np.float64)  # None → NaN
        except (TypeError, ValueError):
            return np.array([_to_float(v) for v in values], dtype=np.float64)
    if kind == _BOOL:
        return np.array([bool(v) for v in values], dtype=bool)
    return np.array(["" if v is None else str(v) for v in values], dtype=str)


def _to_float(value: object) -> float:
    try:
        return math.nan if value is None else float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return math.nan


class _ColumnBuilder:
    """Numpy columns of one record topic, built a batch (a chunk's messages) at a time.

    The semantics of ``records_to_columns`` over the whole topic: a column's type is that of its first non-null
    value (bool, number, else string); a key missing from a record, or null, is NaN, False or "" there."""

    def __init__(self, fields: Collection[str] | None) -> None:
        self.fields = None if fields is None else frozenset(fields)
        self.times: list[np.ndarray] = []
        self.parts: dict[str, list[tuple[int, np.ndarray | int]]] = {}
        """key → [(kind, array) or (_NONE, count)] per batch; a key first seen later is backfilled."""
        self.count = 0
        self.pending_times: list[int] = []
        self.pending: list[bytes] = []

    def add(self, log_time: int, data: bytes) -> None:
        self.pending_times.append(log_time)
        self.pending.append(data)

    def flush(self) -> None:
        if not self.pending:
            return
        recs = _loads_many(self.pending)
        times = self.pending_times
        self.pending = []
        self.pending_times = []
        n = len(recs)
        keys: dict[str, None] = dict.fromkeys(recs[0])
        if any(len(r) != len(keys) or r.keys() != keys.keys() for r in recs):
            for r in recs:
                for k in r:
                    keys.setdefault(k, None)
        wanted = self.fields
        parts = self.parts
        for key in keys:
            if wanted is not None and key not in wanted:
                continue
            values = [r.get(key) for r in recs]
            kind = _NONE
            for v in values:
                if v is not None:
                    kind = _kind(v)
                    break
            col = parts.get(key)
            if col is None:
                col = parts[key] = [(_NONE, self.count)] if self.count else []
            col.append((kind, n) if kind == _NONE else (kind, _array(values, kind)))
        for key, col in parts.items():
            if key not in keys:
                col.append((_NONE, n))
        self.times.append(np.asarray(times, dtype=np.int64))
        self.count += n

    def columns(self) -> Columns:
        self.flush()
        cols: Columns = {"log_time_ns": np.concatenate(self.times) if self.times else np.zeros(0, np.int64)}
        self.times = []
        for key in list(self.parts):
            cols[key] = _join(self.parts.pop(key))
        return cols


def _join(parts: list[tuple[int, np.ndarray | int]]) -> np.ndarray:
    """One column from its batches: the first non-null batch's type wins, the others are converted to it."""
    kind = next((k for k, _ in parts if k != _NONE), _FLOAT)
    dtype: Any = {_FLOAT: np.float64, _BOOL: bool, _STR: str}[kind]
    out: list[np.ndarray] = []
    for k, part in parts:
        if k == _NONE:
            n = int(part)
            fill: Any = math.nan if kind == _FLOAT else (False if kind == _BOOL else "")
            out.append(np.full(n, fill, dtype=dtype))
        elif k == kind:
            out.append(part)  # type: ignore[arg-type]
        elif kind == _STR:
            out.append(np.array([str(v) for v in part.tolist()], dtype=str))  # type: ignore[union-attr]
        elif kind == _FLOAT and k == _BOOL:
            out.append(part.astype(np.float64))  # type: ignore[union-attr]
        elif kind == _BOOL:
            out.append(np.array([bool(v) for v in part.tolist()], dtype=bool))  # type: ignore[union-attr]
        else:  # strings in a numeric column: what parses as a number, else NaN
            out.append(np.array([_to_float(v) for v in part.tolist()], dtype=np.float64))  # type: ignore[union-attr]
    if not out:
        return np.zeros(0, dtype=dtype)
    return out[0] if len(out) == 1 else np.concatenate(out)


def _loads_many(datas: list[bytes]) -> list[dict[str, Any]]:
    """Many JSON objects in one orjson call (a JSON array of them); one by one if that fails."""
    try:
        recs = orjson.loads(b"[" + b",".join(datas) + b"]")
        if all(isinstance(r, dict) for r in recs):
            return recs
    except orjson.JSONDecodeError:
        pass
    out: list[dict[str, Any]] = []
    for d in datas:
        try:
            rec = json.loads(d)
        except ValueError:
            rec = {}
        out.append(rec if isinstance(rec, dict) else {})
    return out


def records_to_columns(times: Sequence[int], records: Sequence[Mapping[str, Any]]) -> Columns:
    """Flat JSON records to numpy columns: numbers (and null) → float64 (NaN), bools → bool, else str.

    A key missing from some records is NaN there (or "" for strings, False for booleans).
    """
    keys: dict[str, None] = {}
    for rec in records:
        for key in rec:
            keys.setdefault(key, None)
    cols: Columns = {"log_time_ns": np.asarray(times, dtype=np.int64)}
    for key in keys:
        values = [rec.get(key) for rec in records]
        sample = next((v for v in values if v is not None), None)
        cols[key] = _array(values, _kind(sample) if sample is not None else _FLOAT)
    return cols


# ---- the MCAP record walker ------------------------------------------------------------------------------
MCAP_MAGIC = b"\x89MCAP0\r\n"
_OP_HEADER = 0x01
_OP_FOOTER = 0x02
_OP_SCHEMA = 0x03
_OP_CHANNEL = 0x04
_OP_MESSAGE = 0x05
_OP_CHUNK = 0x06
_OP_METADATA = 0x0C
_OP_DATA_END = 0x0F
_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_MAX_RECORD = 1 << 31
"""A record claiming more than this is taken as garbage (a corrupt or foreign file), not allocated."""


class _Cut(Exception):
    """The file ends inside a record (a killed run) or a record is corrupt: stop reading here."""


def _string(buf: bytes | memoryview, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    if pos + n > len(buf):
        raise _Cut
    return bytes(buf[pos : pos + n]).decode("utf-8", errors="replace"), pos + n


def _string_map(buf: bytes | memoryview, pos: int) -> tuple[dict[str, str], int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    end = pos + n
    out: dict[str, str] = {}
    while pos < end:
        key, pos = _string(buf, pos)
        value, pos = _string(buf, pos)
        out[key] = value
    return out, end


def _decompressor(name: str) -> Callable[[bytes, int], bytes]:
    if name == "":
        return lambda data, size: data
    if name == "zstd":
        import zstandard

        dctx = zstandard.ZstdDecompressor()
        return lambda data, size: dctx.decompress(data, max_output_size=size)
    if name == "lz4":
        import lz4.frame

        return lambda data, size: lz4.frame.decompress(data)
    raise _Cut


@dataclass
class _Walk:
    """What a pass over the file collects besides the messages."""

    channels: dict[int, tuple[str, int]] = field(default_factory=dict)
    """channel id → (topic, schema id)."""
    schema_names: dict[int, str] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    truncated: bool = True
    records: int = 0


def _walk(path: Path, on_message: Callable[[str, int, memoryview], None], walk: _Walk) -> None:
    """Every message of the file, in order, to ``on_message(topic, log_time, data)``; records in ``walk``."""
    decompressors: dict[str, Callable[[bytes, int], bytes]] = {}
    channels = walk.channels

    def records(buf: bytes | memoryview) -> None:
        view = memoryview(buf)
        pos = 0
        end = len(view)
        while pos < end:
            if pos + 9 > end:
                raise _Cut
            op, length = _RECORD_HEAD.unpack_from(view, pos)
            pos += 9
            if pos + length > end:
                raise _Cut
            body = view[pos : pos + length]
            pos += length
            handle(op, body)

    def handle(op: int, body: memoryview) -> None:
        if op == _OP_MESSAGE:
            ch_id, _seq, log_time, _pub = _MESSAGE_HEAD.unpack_from(body, 0)
            ch = channels.get(ch_id)
            if ch is not None:
                on_message(ch[0], log_time, body[22:])
        elif op == _OP_CHUNK:
            (size,) = _U64.unpack_from(body, 16)
            compression, p = _string(body, 28)
            (n,) = _U64.unpack_from(body, p)
            p += 8
            data = bytes(body[p : p + n])
            if len(data) != n:
                raise _Cut
            dec = decompressors.get(compression)
            if dec is None:
                dec = decompressors[compression] = _decompressor(compression)
            try:
                raw = dec(data, size)
            except Exception as exc:  # a corrupt chunk (zstandard/lz4 raise their own errors)
                raise _Cut from exc
            records(raw)
        elif op == _OP_CHANNEL:
            (ch_id,) = _U16.unpack_from(body, 0)
            (schema_id,) = _U16.unpack_from(body, 2)
            topic, _ = _string(body, 4)
            channels.setdefault(ch_id, (topic, schema_id))
        elif op == _OP_SCHEMA:
            (schema_id,) = _U16.unpack_from(body, 0)
            name, _ = _string(body, 2)
            walk.schema_names.setdefault(schema_id, name)
        elif op == _OP_METADATA:
            name, p = _string(body, 0)
            walk.metadata[name], _ = _string_map(body, p)
        elif op == _OP_FOOTER:
            walk.truncated = False

    with open(path, "rb") as f:
        head = f.read(len(MCAP_MAGIC))
        if head != MCAP_MAGIC:
            if MCAP_MAGIC.startswith(head):
                return  # empty, or killed before its header: an empty, cut-short log
            raise RigctlError(f"{path}: not an MCAP run log (bad magic)")
        try:
            _walk_file(f, handle, walk)
        except (_Cut, struct.error, UnicodeDecodeError, MemoryError):
            pass  # a cut-off record: everything before it was read
        except OSError as exc:
            raise RigctlError(f"{path}: cannot read: {exc}") from exc


def _walk_file(f: IO[bytes], handle: Callable[[int, memoryview], None], walk: _Walk) -> None:
    read = f.read
    while True:
        head = read(9)
        if not head:
            return
        if len(head) < 9:
            raise _Cut
        op, length = _RECORD_HEAD.unpack(head)
        if length > _MAX_RECORD:
            raise _Cut
        body = read(length)
        if len(body) < length:
            raise _Cut
        walk.records += 1
        handle(op, memoryview(body))
        if op == _OP_FOOTER:
            return


def read_run(path: Path | str, *, fields: Collection[str] | None = None) -> Run:
    """Read a run log written by ``RunLog`` (complete or truncated by a crash) into a ``Run``.

    ``fields``: keep only these fields of the record topics (``/rig/state``, ``/sim/truth``,
    ``/control/<name>``; ``log_time_ns`` always): less memory and time when only some are needed (``rigctl
    report`` without plots). Frames are read when ``Run.frames`` is first used."""
    path = Path(path)
    if not path.is_file():
        raise RigctlError(f"{path}: no such run log")
    builders: dict[str, _ColumnBuilder] = {}
    events: list[Event] = []
    event_topic = schemas.TOPIC_EVENTS
    frames_topic = schemas.TOPIC_FRAMES

    def on_message(topic: str, log_time: int, data: memoryview) -> None:
        if topic == frames_topic:
            return
        if topic == event_topic:
            try:
                r = json.loads(bytes(data))
            except ValueError:
                r = {}
            if isinstance(r, dict):
                events.append(
                    Event(log_time, int(r.get("level", 0)), str(r.get("message", "")), str(r.get("name", "")))
                )
            return
        b = builders.get(topic)
        if b is None:
            b = builders[topic] = _ColumnBuilder(fields)
        b.add(log_time, bytes(data))
        if len(b.pending) >= 2048:
            b.flush()

    walk = _Walk()
    _walk(path, on_message, walk)
    empty = _ColumnBuilder(None)
    state = builders.pop(schemas.TOPIC_STATE, empty).columns()
    truth = builders.pop(schemas.TOPIC_TRUTH, empty).columns()
    control = {
        topic[len(schemas.CONTROL_PREFIX) :]: b.columns()
        for topic, b in builders.items()
        if topic.startswith(schemas.CONTROL_PREFIX)
    }
    summary = {k: decode_metadata_value(v) for k, v in walk.metadata.get("summary", {}).items()}
    topic_schemas = {topic: walk.schema_names.get(sid, "") for topic, sid in walk.channels.values()}
    return Run(
        path=path,
        metadata=walk.metadata,
        state=state,
        control=control,
        truth=truth,
        events=events,
        summary=summary,
        truncated=walk.truncated,
        schemas=topic_schemas,
    )


def read_frames(path: Path | str) -> Frames:
    """Only ``/can/frames`` of a run log, as columns (what ``Run.frames`` reads on first use)."""
    path = Path(path)
    times: list[int] = []
    datas: list[bytes] = []
    cols: dict[str, list[Any]] = {
        k: [] for k in ("bus_timestamp_s", "id", "extended", "dlc", "direction", "data")
    }
    topic_wanted = schemas.TOPIC_FRAMES

    def drain() -> None:
        recs = _loads_many(datas)
        cols["bus_timestamp_s"].extend([r.get("bus_timestamp_s") for r in recs])
        cols["id"].extend([r["id"] for r in recs])
        cols["extended"].extend([r["extended"] for r in recs])
        cols["dlc"].extend([r["dlc"] for r in recs])
        cols["direction"].extend([r["direction"] for r in recs])
        cols["data"].extend([bytes(r["data"]) for r in recs])
        datas.clear()

    def on_message(topic: str, log_time: int, data: memoryview) -> None:
        if topic == topic_wanted:
            times.append(log_time)
            datas.append(bytes(data))
            if len(datas) >= 4096:
                drain()

    _walk(path, on_message, _Walk())
    if datas:
        drain()
    return Frames(
        log_time_ns=np.asarray(times, dtype=np.int64),
        bus_timestamp_s=np.array(cols["bus_timestamp_s"], dtype=np.float64),
        arbitration_id=np.asarray(cols["id"], dtype=np.int64),
        extended=np.asarray(cols["extended"], dtype=bool),
        dlc=np.asarray(cols["dlc"], dtype=np.int64),
        direction=np.asarray(cols["direction"], dtype=str),
        data=cols["data"],
    )


def topic_digests(path: Path | str) -> dict[str, tuple[int, str]]:
    """Per topic: the message count and a SHA-256 of every payload in file order.

    Why: "this change moved no float" is shown by two runs' logs being equal topic by topic (the compiled
    build's test, ``bench/run_digests.py``). ``/events`` is digested without its wall-clock time and the
    caller's file, which name the run and the install, not what happened. Works on a killed run's file.
    """
    digests: dict[str, Any] = {}
    counts: dict[str, int] = {}

    def on_message(topic: str, _log_time: int, data: memoryview) -> None:
        payload: bytes = bytes(data)
        if topic == schemas.TOPIC_EVENTS:
            rec = json.loads(payload)
            payload = json.dumps([rec["level"], rec["message"], rec["name"]]).encode()
        digests.setdefault(topic, hashlib.sha256()).update(payload)
        counts[topic] = counts.get(topic, 0) + 1

    _walk(Path(path), on_message, _Walk())
    return {t: (counts[t], d.hexdigest()) for t, d in sorted(digests.items())}
