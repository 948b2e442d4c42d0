"""Progress reporting that the experiments call without knowing whether a terminal is watching.

`Reporter.task(description, total)` returns a context manager yielding an ``advance()`` callable. The CLI uses
`RichReporter` (rich progress bars on stderr); library calls, notebooks and tests use the silent default.

When stderr is not a terminal (a log file, CI, a notebook cell running the CLI) there are no live bars, and a
long command would stay silent for minutes between its task lines; `lpmtool.heartbeat.Heartbeat` (entered by ``lpmtool`` around
long commands) then writes a line whenever nothing was written on stdout or stderr for `HEARTBEAT_S` (6) seconds,
saying which task is running and how far it is (tasks of any reporter record themselves in
`lpmtool.heartbeat.current_tasks`).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from typing import Any

from lpmtool.heartbeat import _tracked

Advance = Callable[[int], None]


class Reporter:
    """Silent progress: the default for library use."""

    @contextlib.contextmanager
    def task(self, description: str, total: int) -> Iterator[Advance]:
        with _tracked(description, total) as entry:
            yield lambda n=1: entry.__setitem__(1, entry[1] + n)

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
        if self.console.is_terminal:
            self.progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self.console.is_terminal:
            self.progress.stop()

    @contextlib.contextmanager
    def task(self, description: str, total: int) -> Iterator[Advance]:
        with _tracked(description, total) as entry:
            if not self.console.is_terminal:  # a log file: a line per finished task (and `Heartbeat` lines)
                start = time.perf_counter()
                yield lambda n=1: entry.__setitem__(1, entry[1] + n)
                self.console.print(f"{description}: {total} done in {time.perf_counter() - start:.1f} s")
                return
            task_id = self.progress.add_task(description, total=max(total, 1))

            def advance(n: int = 1) -> None:
                entry[1] += n
                self.progress.advance(task_id, n)

            try:
                yield advance
            finally:
                self.progress.update(task_id, completed=max(total, 1))

    def note(self, message: str) -> None:
        self.progress.console.print(message)
