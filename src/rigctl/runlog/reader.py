"""Read a run log back into numpy columns, including a file cut short by a crash.

Why a record-by-record stream read instead of python mcap's ``make_reader(...).iter_messages()``: the seeking
reader relies on the summary section, which a SIGKILLed run never wrote, and then yields nothing. The stream
reader walks the records from the start and stops cleanly at the first incomplete one, so everything in
complete chunks (all but the last ``flush_s`` or so of the run) is read.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import McapError
from mcap.records import Channel, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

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
    ``state["phase"]`` a str array, booleans are bool arrays; each also has ``log_time_ns``."""

    path: Path
    metadata: dict[str, dict[str, str]]
    state: Columns
    control: dict[str, Columns]
    truth: Columns
    events: list[Event]
    frames: Frames
    summary: dict[str, Any]
    """The run summary the runner wrote (metadata ``summary``), values decoded; empty if there is none."""
    truncated: bool
    """True when the file ends before the MCAP footer (the run was killed)."""
    schemas: dict[str, str] = field(default_factory=dict)
    """Topic → schema name, for every channel in the file."""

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
        if isinstance(sample, bool):
            cols[key] = np.asarray([bool(v) for v in values], dtype=bool)
        elif isinstance(sample, int | float) or sample is None:
            cols[key] = np.asarray([np.nan if v is None else v for v in values], dtype=np.float64)
        else:
            cols[key] = np.asarray(["" if v is None else str(v) for v in values], dtype=str)
    return cols


MCAP_MAGIC = b"\x89MCAP0\r\n"


def _is_mcap_start(path: Path) -> bool:
    """True for an empty file or one that starts with (a prefix of) the MCAP magic."""
    with open(path, "rb") as f:
        head = f.read(len(MCAP_MAGIC))
    return MCAP_MAGIC.startswith(head)


def _iter_records(path: Path) -> tuple[list[Any], bool]:
    """All records of the file in order, and whether the file was cut short."""
    out: list[Any] = []
    truncated = True
    with open(path, "rb") as f:
        reader = StreamReader(f, skip_magic=False, emit_chunks=False)
        try:
            for rec in reader.records:
                out.append(rec)
                if isinstance(rec, Footer):
                    truncated = False
        except (McapError, EOFError, struct.error, ValueError, OSError, RuntimeError) as exc:
            # a cut-off record raises one of these (zstandard/lz4 raise their own subclasses of them);
            # a run killed before its first flush leaves the magic alone, or nothing: an empty, cut-short log
            if not out and not _is_mcap_start(path):
                raise RigctlError(f"{path}: not an MCAP run log ({exc or type(exc).__name__})") from exc
    return out, truncated


def read_run(path: Path | str) -> Run:
    """Read a run log written by ``RunLog`` (complete or truncated by a crash) into a ``Run``."""
    path = Path(path)
    if not path.is_file():
        raise RigctlError(f"{path}: no such run log")
    records, truncated = _iter_records(path)
    channels: dict[int, Channel] = {}
    schema_names: dict[int, str] = {}
    metadata: dict[str, dict[str, str]] = {}
    by_topic: dict[str, tuple[list[int], list[Any]]] = {}
    for rec in records:
        if isinstance(rec, Message):
            ch = channels.get(rec.channel_id)
            if ch is None:
                continue
            times, datas = by_topic.setdefault(ch.topic, ([], []))
            times.append(rec.log_time)
            datas.append(rec.data)
        elif isinstance(rec, Channel):
            channels.setdefault(rec.id, rec)
        elif isinstance(rec, Schema):
            schema_names.setdefault(rec.id, rec.name)
        elif isinstance(rec, Metadata):
            metadata[rec.name] = dict(rec.metadata)
        elif isinstance(rec, DataEnd):
            continue

    def decoded(topic: str) -> tuple[list[int], list[dict[str, Any]]]:
        times, datas = by_topic.get(topic, ([], []))
        return times, [json.loads(d) for d in datas]

    state = records_to_columns(*decoded(schemas.TOPIC_STATE))
    truth = records_to_columns(*decoded(schemas.TOPIC_TRUTH))
    control = {
        topic[len(schemas.CONTROL_PREFIX) :]: records_to_columns(*decoded(topic))
        for topic in by_topic
        if topic.startswith(schemas.CONTROL_PREFIX)
    }
    ev_times, ev_recs = decoded(schemas.TOPIC_EVENTS)
    events = [
        Event(t, int(r.get("level", 0)), str(r.get("message", "")), str(r.get("name", "")))
        for t, r in zip(ev_times, ev_recs, strict=True)
    ]
    frames = _frames(*decoded(schemas.TOPIC_FRAMES))
    summary = {k: decode_metadata_value(v) for k, v in metadata.get("summary", {}).items()}
    topic_schemas = {ch.topic: schema_names.get(ch.schema_id, "") for ch in channels.values()}
    return Run(
        path=path,
        metadata=metadata,
        state=state,
        control=control,
        truth=truth,
        events=events,
        frames=frames,
        summary=summary,
        truncated=truncated,
        schemas=topic_schemas,
    )


def _frames(times: list[int], recs: Iterable[Mapping[str, Any]]) -> Frames:
    recs = list(recs)
    return Frames(
        log_time_ns=np.asarray(times, dtype=np.int64),
        bus_timestamp_s=np.asarray([r.get("bus_timestamp_s", np.nan) for r in recs], dtype=np.float64),
        arbitration_id=np.asarray([r["id"] for r in recs], dtype=np.int64),
        extended=np.asarray([r["extended"] for r in recs], dtype=bool),
        dlc=np.asarray([r["dlc"] for r in recs], dtype=np.int64),
        direction=np.asarray([r["direction"] for r in recs], dtype=str),
        data=[bytes(r["data"]) for r in recs],
    )
