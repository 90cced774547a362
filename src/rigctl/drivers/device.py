"""What :class:`~rigctl.drivers.hardware.RigHardware` needs of a device driver, and the common case of it.

A device receives one or more contract messages (each validated by its :class:`~rigctl.can.validate.RxChannel`),
routes each to a handler by frame ID, and makes one reading per cycle. ``RigHardware`` builds its routing
table, its list of validation channels (``rigctl check``, stale floors) and the cycle's readings from these
three methods only, so adding a device is its driver class and one row of ``RigHardware``'s device table.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

import can

from rigctl.can.validate import RxChannel

FrameHandler = Callable[[can.Message, float], None]


class Device(Protocol):
    def routes(self) -> Mapping[int, FrameHandler]:
        """Frame ID → the handler of frames with that ID."""
        ...

    def rx_channels(self) -> Sequence[RxChannel]:
        """The validation channels of every message the device receives."""
        ...

    def reading(self, now_s: float) -> Any:
        """This cycle's reading (a dataclass with ``valid`` and ``stale``)."""
        ...


class SingleMessageDevice:
    """A device that receives one message (``self.rx``) and handles it in ``handle``."""

    rx: RxChannel

    def handle(self, msg: can.Message, now_s: float) -> None:
        """Validates a frame of ``rx`` (``rx.accept_values``) and takes its values: each driver's own."""
        raise NotImplementedError

    def routes(self) -> Mapping[int, FrameHandler]:
        return {self.rx.frame_id: self.handle}

    def rx_channels(self) -> Sequence[RxChannel]:
        return (self.rx,)
