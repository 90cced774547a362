"""Open the python-can bus the rig config names, with kernel filters for the IDs rigctl consumes.

``can.Bus(..., ignore_config=True)``: python-can's config files and ``CAN_*`` environment variables are never
read, so what runs is exactly what ``configs/rig.yaml`` (or the command line) says.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import can
from cantools.database.can import Database

from rigctl.base.errors import BusError
from rigctl.can.config import BusConfig
from rigctl.can.dbc import RIGCTL_NODE, load_dbc


def consumed_frame_ids(db: Database, node: str = RIGCTL_NODE) -> list[int]:
    """IDs of the messages ``node`` receives: any message with a signal whose receivers include it."""
    ids = set()
    for m in db.messages:
        if node in m.senders:
            continue
        if any(node in s.receivers for s in m.signals):
            ids.add(m.frame_id)
    return sorted(ids)


def watched_frame_ids(db: Database, node: str = RIGCTL_NODE) -> list[int]:
    """What ``node``'s kernel filters pass: the IDs it consumes and the IDs it sends itself. It never
    receives its own frames (``receive_own_messages`` off), so a frame on one of its own IDs is another
    sender's — a masquerade (``BusHealth.masquerade_frames``), which it can only see if the filters let it in.
    """
    own = {m.frame_id for m in db.messages if node in m.senders}
    return sorted(set(consumed_frame_ids(db, node)) | own)


def filters_for(frame_ids: Iterable[int]) -> list[can.typechecking.CanFilter]:
    """One exact-match 11-bit filter per ID (extended frames with the same number do not pass)."""
    return [{"can_id": fid, "can_mask": 0x7FF, "extended": False} for fid in frame_ids]


def open_bus(
    cfg: BusConfig,
    *,
    filters: Sequence[can.typechecking.CanFilter] | None = None,
    receive_own_messages: bool = False,
    db: Database | None = None,
    **kw: Any,
) -> can.BusABC:
    """Open the bus of ``cfg``.

    ``filters`` None means: on SocketCAN with ``cfg.kernel_filters``, kernel filters for the IDs rigctl
    consumes and sends according to the DBC (:func:`watched_frame_ids`), otherwise none; pass ``[]`` for no filters at all (a monitor wants
    everything), or your own list. For the ``virtual`` interface
    ``preserve_timestamps=True`` is set so lockstep timestamps survive. ``kw`` (and ``cfg.interface_options``)
    go to the interface unchanged. Raises :class:`~rigctl.base.errors.BusError` naming interface and channel.
    """
    if filters is None:
        # Only SocketCAN filters in the kernel (and lets error frames through regardless); python-can's
        # software filters elsewhere cost what RigHardware's own routing costs, and would drop error frames.
        kernel = cfg.kernel_filters and cfg.interface == "socketcan"
        filters = filters_for(watched_frame_ids(db or load_dbc(cfg.dbc))) if kernel else []
    options: dict[str, Any] = dict(cfg.interface_options)
    if cfg.interface == "virtual":
        options.setdefault("preserve_timestamps", True)
    elif cfg.interface == "socketcan":
        options.setdefault("ignore_rx_error_frames", not cfg.error_frames)
    else:
        options.setdefault("bitrate", cfg.bitrate)
    options.update(kw)
    try:
        bus = can.Bus(
            channel=cfg.channel,
            interface=cfg.interface,
            ignore_config=True,
            receive_own_messages=receive_own_messages,
            can_filters=list(filters) or None,
            **options,
        )
    except (can.CanError, NotImplementedError, OSError, ValueError, ImportError) as exc:
        raise BusError(f"cannot open CAN bus {cfg.interface}/{cfg.channel}: {exc}") from exc
    return bus
