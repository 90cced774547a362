"""A live progress bar for campaigns on a terminal (rich, on stderr): cells done, passed, crashed, rate."""

from __future__ import annotations

from types import TracebackType
from typing import Any


class ProgressBar:
    """``progress(record, done, total)`` for :func:`rigctl.campaign.campaign.run_campaign`; a context
    manager (the bar lives between ``__enter__`` and ``__exit__``)."""

    def __init__(self, total: int) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self.progress = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[passed]} pass, {task.fields[crashed]} crashed"),
            TimeRemainingColumn(),
            console=Console(stderr=True),
        )
        self.task = self.progress.add_task("cells", total=total, passed=0, crashed=0)
        self.passed = 0
        self.crashed = 0

    def __enter__(self) -> ProgressBar:
        self.progress.start()
        return self

    def __exit__(
        self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.progress.stop()

    def __call__(self, rec: dict[str, Any], done: int, total: int) -> None:
        self.passed += bool(rec.get("pass"))
        self.crashed += rec.get("status") != "ok"
        last = f"{rec.get('cell', rec.get('manoeuvre', ''))} × {rec.get('controller', '')}"
        self.progress.update(
            self.task,
            completed=done,
            description=last[:40],
            passed=self.passed,
            crashed=self.crashed,
        )
