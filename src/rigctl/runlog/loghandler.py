"""``logging`` records into a run log's ``/events``.

A module of its own, kept out of the compiled build (``rigctl/base/build.py``): mypyc cannot make a native
class of a subclass of ``logging.Handler`` (its layout comes from a stub), and since mypy 2.5 it refuses to
build the module that holds one. The handler runs once per log record, not per cycle: nothing to gain there.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rigctl.runlog.writer import RunLog


class EventHandler(logging.Handler):
    """``logging`` → ``/events``: each record becomes one ``foxglove.Log`` message (see ``capture_logging``)."""

    _LEVELS = (
        (logging.CRITICAL, "fatal"),
        (logging.ERROR, "error"),
        (logging.WARNING, "warning"),
        (logging.INFO, "info"),
    )

    def __init__(self, log: RunLog, now_ns: Callable[[], int], level: int) -> None:
        super().__init__(level)
        self._log = log
        self._now_ns = now_ns
        self._busy = threading.local()

    def emit(self, record: logging.LogRecord) -> None:
        if getattr(self._busy, "on", False):
            return  # a record made while writing one (the writer's own libraries): never recurse
        self._busy.on = True
        try:
            level = next((name for no, name in self._LEVELS if record.levelno >= no), "debug")
            try:
                text = record.getMessage()
            except Exception:
                text = str(record.msg)
            if record.exc_info and record.exc_info[1] is not None:
                text = f"{text}: {record.exc_info[1]!r}"
            self._log._event_at(self._now_ns(), level, text, record.name, record.pathname, record.lineno)
        except Exception:
            self.handleError(record)
        finally:
            self._busy.on = False
