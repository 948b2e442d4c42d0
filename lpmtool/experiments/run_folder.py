"""A run that finishes whole or leaves the last one whole: `lpmtool eval`'s output folder, and its interrupts.

`RunFolder(out)` gives the folder a run writes into: a staging folder beside `out` (``.<name>.partial-<pid>``).
`commit()` swaps it into place at the end (the old run renamed aside, the new one renamed in, the old one
removed; SIGINT and SIGTERM held off meanwhile and raised again after), so an interrupt at any point before leaves `out`
exactly as the previous run left it, never a new summary beside old tables. A swap cut short by a power loss (the
old run aside, the new one not yet in) is put back by the next run. `out` must be empty, new, or a previous run
(it holds ``results.json``): eval replaces the whole folder, so it refuses one holding other files.

`stop_on_signals()` turns SIGTERM into an exception like Ctrl-C's, so that both unwind the same way: the staging
folder is removed, the joblib (loky) worker processes are killed and the Dask client closed
(`stop_workers`) before the process exits, with one line (`lpmtool.errors.Interrupted`: exit 130 for SIGINT,
143 for SIGTERM).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
from collections.abc import Callable, Iterator
from pathlib import Path

from lpmtool.atomic import fsync_dir
from lpmtool.errors import BadInput, Interrupted

#: what marks a folder as a previous run of `lpmtool eval`
RUN_FILE = "results.json"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def stage_path(out: Path) -> Path:
    """This process's staging folder for `out` (``.<name>.partial-<pid>`` beside it)."""
    out = Path(out)
    return out.parent / f".{out.name}.partial-{os.getpid()}"


class RunFolder:
    """The staging folder of a run that becomes `out` on `commit` (see the module docstring)."""

    def __init__(self, out: Path) -> None:
        self.out = Path(out)
        if self.out.exists() and not self.out.is_dir():
            raise BadInput(f"--out {self.out}: exists and is not a folder")
        if self.out.resolve() in (Path.cwd().resolve(), *Path.cwd().resolve().parents):
            raise BadInput(f"--out {self.out}: is the working folder or above it; eval replaces its --out folder "
                           "as a whole, give it a folder of its own (e.g. results/)")
        self.parent = self.out.parent
        self._recover()
        if self.out.is_dir() and any(self.out.iterdir()) and not (self.out / RUN_FILE).exists():
            raise BadInput(f"--out {self.out}: holds files that are not an lpmtool eval run (no {RUN_FILE}); eval "
                           "replaces its --out folder as a whole: give it an empty or new folder")
        try:
            self.parent.mkdir(parents=True, exist_ok=True)
            self.stage = stage_path(self.out)
            if self.stage.exists():
                shutil.rmtree(self.stage)
            self.stage.mkdir()
        except OSError as exc:
            raise BadInput(f"--out {self.out}: cannot create the folder ({exc.strerror})") from exc
        if not os.access(self.stage, os.W_OK):
            raise BadInput(f"--out {self.out}: folder is not writable")
        self.committed = False

    def _leftovers(self, kind: str) -> list[tuple[Path, int]]:
        out = []
        for p in self.parent.glob(f".{self.out.name}.{kind}-*") if self.parent.is_dir() else []:
            with contextlib.suppress(ValueError):
                out.append((p, int(p.name.rsplit("-", 1)[1])))
        return out

    def _recover(self) -> None:
        """Put back a previous run left aside by a swap cut short; remove dead runs' staging folders."""
        for old, pid in self._leftovers("old"):
            if _alive(pid) and pid != os.getpid():
                continue
            if not self.out.exists():
                os.rename(old, self.out)
            else:
                shutil.rmtree(old, ignore_errors=True)
        for stage, pid in self._leftovers("partial"):
            if not _alive(pid) or pid == os.getpid():
                shutil.rmtree(stage, ignore_errors=True)

    def commit(self) -> Path:
        """Swap the staging folder in as `out`; returns `out`.

        SIGINT and SIGTERM are held off for the swap by Python-level handlers that only note them (blocking them
        in this thread would not do: CPython runs a handler in the main thread when any other thread, such as
        joblib's, receives the signal), and the first one noted is raised again once the swap is done."""
        held: list[int] = []
        blocked = (signal.SIGINT, signal.SIGTERM)
        previous = {s: signal.signal(s, lambda signum, frame: held.append(signum)) for s in blocked}
        try:
            fsync_dir(self.stage)
            old = self.parent / f".{self.out.name}.old-{os.getpid()}"
            if self.out.exists():
                os.rename(self.out, old)
            os.rename(self.stage, self.out)
            fsync_dir(self.parent)
            self.committed = True
            shutil.rmtree(old, ignore_errors=True)
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
        if held:
            signal.raise_signal(held[0])
        return self.out

    def discard(self) -> None:
        if not self.committed:
            shutil.rmtree(self.stage, ignore_errors=True)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the main thread is, so that it unwinds like Ctrl-C."""


def stop_workers() -> None:
    """Kill the joblib (loky) worker processes this process started, waiting for them to exit."""
    try:
        from joblib.externals.loky import reusable_executor
    except ImportError:  # pragma: no cover - joblib is a dependency
        return
    executor = reusable_executor._executor
    if executor is not None:
        with contextlib.suppress(Exception):
            executor.shutdown(wait=True, kill_workers=True)


@contextlib.contextmanager
def stop_on_signals(what: str | Callable[[], str]) -> Iterator[None]:
    """Within the block SIGTERM raises `Terminated`; SIGINT or SIGTERM stop the workers, then `Interrupted`
    whose line ends with `what` (or what it returns when called then: a signal held off during the swap lands
    after it, when the output folder holds the new run)."""

    def terminated(signum: int, frame: object) -> None:
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, terminated)
    try:
        yield
    except KeyboardInterrupt as exc:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second SIGTERM must not cut the cleanup short
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            stop_workers()
        finally:
            signal.signal(signal.SIGINT, signal.default_int_handler)
        name, code = ("SIGTERM", 143) if isinstance(exc, Terminated) else ("SIGINT", 130)
        where = what() if callable(what) else what
        raise Interrupted(f"stopped by {name}: its worker processes are stopped; {where}", code) from None
    finally:
        signal.signal(signal.SIGTERM, previous)
