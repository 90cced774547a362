"""Test helpers of the driver suite: a rig-side bus factory and a "plant" bus that plays the nodes."""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from typing import Any

import can

from rigctl.can.bus import open_bus
from rigctl.can.calibration import Calibration
from rigctl.can.config import BusConfig
from rigctl.can.dbc import load_dbc
from rigctl.drivers.hardware import RigHardware

_channel_ids = itertools.count()


@dataclass
class Backend:
    """A rig-side bus factory plus a "plant" bus that plays the nodes in the test."""

    name: str
    cfg: BusConfig
    plant: can.BusABC
    opened: list[Any] = field(default_factory=list)
    counters: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.db = load_dbc()

    def hardware(self, *, kernel_filters: bool = True, **kw: Any) -> RigHardware:
        cfg = self.cfg.model_copy(update={"kernel_filters": kernel_filters})
        kw.setdefault("calibration", Calibration())
        hw = RigHardware(open_bus(cfg, db=self.db), dbc=self.db, **kw)
        self.opened.append(hw)
        return hw

    def frame(
        self, name: str, t_s: float = 0.0, *, counter: int | None = None, **values: float
    ) -> can.Message:
        """Encode ``name`` with every signal 0 unless given; the counter auto-increments per message."""
        m = self.db.get_message_by_name(name)
        sig = {s.name: 0 for s in m.signals}
        sig.update(values)
        if "Counter" in sig:
            if counter is None:
                counter = self.counters.get(name, -1) + 1
            self.counters[name] = counter
            sig["Counter"] = counter % 16
        data = m.encode(sig, scaling=True, strict=False)
        return can.Message(arbitration_id=m.frame_id, data=data, is_extended_id=False, timestamp=t_s)

    def send(self, name: str, t_s: float = 0.0, **values: float) -> None:
        self.plant.send(self.frame(name, t_s, **values))
        self.settle()

    def send_raw(self, msg: can.Message) -> None:
        self.plant.send(msg)
        self.settle()

    def settle(self) -> None:
        """Let the kernel deliver frames on SocketCAN (the virtual bus delivers inside send)."""
        if self.name != "virtual":
            time.sleep(0.002)

    def drain_plant(self) -> list[can.Message]:
        self.settle()
        out = []
        while (m := self.plant.recv(0.0)) is not None:
            out.append(m)
        return out


def wheel_count(angle_rad: float, cpr: int = 65536) -> int:
    return math.floor(angle_rad / (2 * math.pi) * cpr) % (1 << 32)
