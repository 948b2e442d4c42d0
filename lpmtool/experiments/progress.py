"""Progress reporting that the experiments call without knowing whether a terminal is watching.

`Reporter.task(description, total)` returns a context manager yielding an ``advance()`` callable. The CLI uses
`RichReporter` (rich progress bars on stderr); library calls, notebooks and tests use the silent default.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from typing import Any

Advance = Callable[[int], None]


class Reporter:
    """Silent progress: the default for library use."""

    @contextlib.contextmanager
    def task(self, description: str, total: int) -> Iterator[Advance]:
        yield lambda n=1: None

    def note(self, message: str) -> None:
        """A one-line status message (ignored when silent)."""


class RichReporter(Reporter):
    """Rich progress bars (one per task, kept on screen when done) on the given console."""

    def __init__(self, console: Any = None) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.console = console or Console(stderr=True)
        self.progress = Progress(TextColumn("{task.description:<34}"), BarColumn(), MofNCompleteColumn(),
                                 TimeElapsedColumn(), TimeRemainingColumn(), console=self.console)

    def __enter__(self) -> RichReporter:
        self.progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.progress.stop()

    @contextlib.contextmanager
    def task(self, description: str, total: int) -> Iterator[Advance]:
        task_id = self.progress.add_task(description, total=max(total, 1))
        try:
            yield lambda n=1: self.progress.advance(task_id, n)
        finally:
            self.progress.update(task_id, completed=max(total, 1))

    def note(self, message: str) -> None:
        self.progress.console.print(message)
