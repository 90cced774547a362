"""Raw traffic to the files CAN tools read, through python-can's own writers (``can.Logger``).

candump ``.log`` (``candump -L`` format: replay with ``canplayer``, decode with ``cantools decode rig.dbc <
FILE``), Vector ``.asc`` and ``.blf``, ASAM ``.mf4`` (needs ``asammdf``: ``pip install 'rigctl[mf4]'``).
``rigctl export RUN.mcap --format FMT`` and ``rigctl monitor --candump`` use this module.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from datetime import datetime, timedelta
from pathlib import Path

import can

from rigctl.base.errors import RigctlError
from rigctl.can.dbc import load_dbc

FORMATS: dict[str, str] = {"log": ".log", "asc": ".asc", "blf": ".blf", "mf4": ".mf4"}
"""``--format`` name → the file suffix by which ``can.Logger`` picks its writer."""


class CandumpExporter:
    """Write frames as they come; usable as the ``on_frame(msg, direction)`` tap of RigHardware.

    Error frames keep their SocketCAN error class in the ID (``2000xxxx#``), as candump writes them.
    Every line is written with ``channel`` (the candump interface column), whatever the bus called itself,
    and direction R/T from the tap's ``direction``.
    """

    def __init__(self, path: str | Path, *, channel: str = "can0", append: bool = False) -> None:
        self.path = Path(path)
        self.channel = channel
        self._writer = can.CanutilsLogWriter(self.path, channel=channel, append=append)
        self.frames = 0

    def __call__(self, msg: can.Message, direction: str = "rx") -> None:
        is_rx = direction != "tx"
        if msg.is_error_frame:
            # python-can writes every error frame as CAN_ERR_BUSERROR; keep the real error class bits
            cls = 0x20000000 | (msg.arbitration_id & 0x1FFFFFFF)
            self._writer.file.write(
                f"({msg.timestamp:f}) {self.channel} {cls:08X}#{bytes(msg.data).hex().upper()}\n"
            )
            self.frames += 1
            return
        if msg.channel != self.channel or msg.is_rx != is_rx:
            msg = can.Message(
                timestamp=msg.timestamp,
                arbitration_id=msg.arbitration_id,
                is_extended_id=msg.is_extended_id,
                is_remote_frame=msg.is_remote_frame,
                is_error_frame=msg.is_error_frame,
                dlc=msg.dlc,
                data=msg.data,
                channel=self.channel,
                is_rx=is_rx,
                check=False,
            )
        self._writer.on_message_received(msg)
        self.frames += 1

    def close(self) -> None:
        self._writer.stop()

    def __enter__(self) -> CandumpExporter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def export_candump(
    frames: Iterable[can.Message | tuple[can.Message, str]], path: str | Path, *, channel: str = "can0"
) -> int:
    """Write ``frames`` (messages, or (message, "rx"/"tx") pairs) to a candump log; returns the count."""
    with CandumpExporter(path, channel=channel) as out:
        for item in frames:
            if isinstance(item, tuple):
                out(item[0], item[1])
            else:
                out(item, "tx" if not item.is_rx else "rx")
        return out.frames


def decode_candump(
    path: str | Path, dbc: str | Path | None = None
) -> list[tuple[float, str, dict[str, float]]]:
    """Read a candump log back with cantools' log reader: (timestamp, message name, signals) per known frame."""
    from cantools.logreader import Parser

    db = load_dbc(dbc)
    out: list[tuple[float, str, dict[str, float]]] = []
    with open(path, encoding="ascii") as fh:
        for entry in Parser(fh):
            try:
                msg = db.get_message_by_frame_id(entry.frame_id)
            except KeyError:
                continue
            stamp = entry.timestamp
            if isinstance(stamp, datetime):
                ts = stamp.timestamp()
            elif isinstance(stamp, timedelta):
                ts = stamp.total_seconds()
            else:
                ts = math.nan
            values = msg.decode(entry.data, decode_choices=False)
            out.append((ts, msg.name, dict(values)))  # type: ignore[arg-type]
    return out


def _writer(path: Path, fmt: str, channel: str) -> can.Listener:
    """python-can's writer for ``fmt`` (chosen by suffix, as ``can.Logger`` does)."""
    if fmt == "log":
        return can.CanutilsLogWriter(path, channel=channel)
    if fmt == "mf4":
        try:
            import asammdf  # noqa: F401  (python-can's MF4Writer needs it)
        except ImportError:
            raise RigctlError(
                "--format mf4 needs asammdf: pip install 'rigctl[mf4]' (or python-can[mf4])"
            ) from None
    return can.Logger(path)  # Logger() returns the writer its suffix names


def export_frames(
    frames: Iterable[can.Message], path: str | Path, fmt: str = "log", *, channel: str = "can0"
) -> int:
    """Write ``frames`` (messages with ``is_rx`` set for direction) to ``path`` in ``fmt`` (log, asc, blf,
    mf4) with python-can's writer; returns the count. The file's suffix must be the format's."""
    if fmt not in FORMATS:
        raise RigctlError(f"--format {fmt!r}: expected one of {', '.join(FORMATS)}")
    p = Path(path)
    if p.suffix.lower() != FORMATS[fmt]:
        raise RigctlError(f"{p}: a {fmt} file must end in {FORMATS[fmt]} (python-can picks the writer by it)")
    if fmt == "log":
        with CandumpExporter(p, channel=channel) as out:  # keeps error frames' class bits
            for msg in frames:
                out(msg, "rx" if msg.is_rx else "tx")
            return out.frames
    writer = _writer(p, fmt, channel)
    n = 0
    try:
        for msg in frames:
            writer.on_message_received(msg)
            n += 1
    finally:
        writer.stop()
    return n
