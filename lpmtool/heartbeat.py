"""A progress line at least every 10 s (after `HEARTBEAT_S` of silence) while a long command runs off a terminal.

Kept apart from `lpmtool.experiments.progress` (which imports the experiments) so that the CLI can enter it
around any long command for the cost of a thread. The reporters of `lpmtool.experiments.progress` record their
running tasks in `current_tasks`; the heartbeat line names the innermost one and its count.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any, TextIO

#: Silence (s) on stdout and stderr after which a long command off a terminal writes a progress line: 6 s, so
#: that with the 0.5 s polling and a loaded machine the lines still come at least every 10 s. (A Python thread:
#: a C call that holds the GIL for longer delays it.)
HEARTBEAT_S = 6.0

#: The tasks running now, innermost last: [description, done, total, started].
current_tasks: list[list[Any]] = []


@contextlib.contextmanager
def _tracked(description: str, total: int) -> Iterator[list[Any]]:
    entry = [description, 0, total, time.perf_counter()]
    current_tasks.append(entry)
    try:
        yield entry
    finally:
        with contextlib.suppress(ValueError):
            current_tasks.remove(entry)


class _Watched:
    """A text stream that remembers when it was last written to."""

    def __init__(self, stream: TextIO, beat: Heartbeat) -> None:
        self._stream, self._beat = stream, beat

    def write(self, text: str) -> int:
        if text:
            self._beat.last_write = time.monotonic()
        return self._stream.write(text)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


class Heartbeat:
    """Write ``lpmtool: <label>: <task> n/total, t s`` on stderr whenever stdout and stderr were silent for
    `interval` seconds, until the block ends. A daemon thread; the streams are wrapped only inside the block."""

    def __init__(self, label: str, *, interval: float = HEARTBEAT_S) -> None:
        self.label, self.interval = label, interval
        self.last_write = time.monotonic()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._saved: tuple[TextIO, TextIO] | None = None
        self._started = time.perf_counter()

    def __enter__(self) -> Heartbeat:
        self._saved = (sys.stdout, sys.stderr)
        sys.stdout, sys.stderr = _Watched(sys.stdout, self), _Watched(sys.stderr, self)  # type: ignore[assignment]
        self._thread = threading.Thread(target=self._run, name="lpmtool-heartbeat", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        if self._saved is not None:
            sys.stdout, sys.stderr = self._saved

    def line(self) -> str:
        elapsed = time.perf_counter() - self._started
        if current_tasks:
            description, done, total, started = current_tasks[-1]
            return (f"lpmtool: {self.label}: {description}: {done}/{total} "
                    f"({time.perf_counter() - started:.0f} s; {elapsed:.0f} s in all)")
        return f"lpmtool: {self.label}: working ({elapsed:.0f} s)"

    def _run(self) -> None:
        while not self._stop.wait(min(0.5, self.interval / 4)):
            if time.monotonic() - self.last_write >= self.interval:
                stream = self._saved[1] if self._saved else sys.__stderr__
                print(self.line(), file=stream, flush=True)
                self.last_write = time.monotonic()
