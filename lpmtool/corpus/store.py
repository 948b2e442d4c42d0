"""Durable storage for the corpus: atomic rewrites, the annotators' append-only logs, and their writer lock.

Why these three:

- `atomic_write_text` (`lpmtool.atomic`, the package's one helper) replaces a whole file (the committed corpus, a
  repaired or compacted log) so that a reader or a crash sees either the old or the new content, never half of
  it; the file keeps its mode (a new one gets 0666 minus the umask).
- `AnnotatorLog` is the file one annotator's corrections live in (``annotators/<name>.jsonl``): one full node map
  per (instruction, space) per line, appended and fsynced as soon as the annotator saves. The latest line for an
  (instruction, space) wins; `compact()` rewrites the file atomically with only the latest lines.
- `WriterLock` (``annotators/<name>.lock``, `fcntl.flock`) keeps a second `lpmtool annotate` from interleaving
  appends to the same log. The lock dies with its process, so a crash never leaves a stale lock.

A record reaches the disk whole or not at all. `record` notes the file's length, appends the line, fsyncs, and
when any of that fails (a full disk, an I/O error, Ctrl-C) cuts the file back to that length before raising: the
caller keeps the edit pending and retries, and the retry never lands after a fragment. If even the cut-back
fails, the next `record` sees the length it did not expect and repairs the file first. A kill -9 in the middle
of a write can still leave a torn last line; so can a file edited by hand. Every load therefore recovers: lines
that are not complete, well-formed records (torn, bad JSON, wrong shape) are moved to the side file
``annotators/<name>.jsonl.rejected`` (appended, fsynced; never read back) and the log is rewritten atomically
without them, with a one-line notice (`repair_log`, `read_log`). Readers that cannot take the writer lock (an
annotate holds it, or the folder is read-only) skip those lines in memory and say so instead.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import logging
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import IO

from lpmtool.atomic import atomic_write_text, fsync_dir
from lpmtool.corpus.records import SPACES, AnnotatorRecord
from lpmtool.errors import BadInput

ANNOTATORS_DIR = "annotators"
REJECTED_SUFFIX = ".rejected"
#: where load notices go (stderr by default: "lpmtool: notice: ...")
log = logging.getLogger("lpmtool.corpus")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def jsonl_text(records: Sequence[Mapping[str, object]]) -> str:
    """Records as JSONL: one compact JSON object a line, keys in the given order, a final newline."""
    return "".join(json.dumps(r, ensure_ascii=False, separators=(", ", ": ")) + "\n" for r in records)


def check_annotator_name(name: str) -> str:
    if not _NAME.match(name or "") or name == "gold":
        raise BadInput(f"bad annotator name {name!r}: use letters, digits, '_', '-', '.' (and not 'gold')")
    return name


def annotator_path(corpus_dir: str | os.PathLike[str], name: str) -> Path:
    return Path(corpus_dir) / ANNOTATORS_DIR / f"{check_annotator_name(name)}.jsonl"


class WriterLock:
    """An exclusive, non-blocking `fcntl.flock` on a lock file; the holder's pid is written into the file.

    `acquire()` raises `BadInput("annotator file ... is open in another lpmtool annotate (pid N)")` if another
    open file (another process, or another `WriterLock` in this one) holds it.
    """

    def __init__(self, lock_path: str | os.PathLike[str], what: str) -> None:
        self.path = Path(lock_path)
        self.what = what
        self._fh: IO[str] | None = None

    @property
    def held(self) -> bool:
        return self._fh is not None

    def acquire(self) -> None:
        if self._fh is not None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fh = open(self.path, "a+", encoding="utf-8")
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            fh.seek(0)
            pid = fh.read().strip() or "?"
            fh.close()
            if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise BadInput(f"{self.what} is open in another lpmtool annotate (pid {pid}); "
                               "close it there first") from None
            raise
        fh.seek(0)
        fh.truncate()
        fh.write(f"{os.getpid()}\n")
        fh.flush()
        self._fh = fh

    def release(self) -> None:
        if self._fh is None:
            return
        try:
            fcntl.flock(self._fh.fileno(), fcntl.LOCK_UN)
        finally:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> WriterLock:
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def now_iso() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds").replace("+00:00", "Z")


class AnnotatorLog:
    """One annotator's corrections: ``<corpus_dir>/annotators/<name>.jsonl`` (append-only, latest line wins).

    Reading (`latest`, `records`) needs no lock. Writing (`record`, `compact`) takes the writer lock on first use
    (or use the log as a context manager / call `acquire()` up front to fail early when another annotate holds
    it, or the folder cannot be written: both `BadInput`). `acquire` repairs the file (`repair_log`) and says
    what it moved in `repaired`. `record` validates the node map's shape, not its symbols: the caller (the TUI)
    edits maps that the corpus loader validated, and `load_corpus` re-validates everything on the next load.

    Examples
    --------
    >>> with AnnotatorLog(corpus_dir, "alice") as log:          # doctest: +SKIP
    ...     log.record("scene01-03", "perceptual", {"/": ["cd:blue"], "/0": []}, reviewed=True)
    """

    def __init__(self, corpus_dir: str | os.PathLike[str], name: str) -> None:
        self.name = check_annotator_name(name)
        self.corpus_dir = Path(corpus_dir)
        self.path = annotator_path(corpus_dir, name)
        self.lock = WriterLock(self.path.with_suffix(".lock"), f"annotator file {self.path}")
        self.repaired: str | None = None  # what acquire() moved out of the file, if anything
        self._good_size: int | None = None  # the length of the file up to its last whole record

    # -- writing ---------------------------------------------------------------------------------------------
    def acquire(self) -> AnnotatorLog:
        """Take the writer lock and repair the file; `BadInput` (one line) when either is impossible."""
        try:
            self.lock.acquire()
        except OSError as exc:
            raise BadInput(unwritable_message(self.path, exc)) from None
        try:
            if self.path.exists():  # an immutable or read-only file in a writable folder: say so now
                os.close(os.open(self.path, os.O_WRONLY | os.O_APPEND))
            self.repaired = repair_log(self.path) or self.repaired
            self._good_size = self._size()
        except OSError as exc:
            self.lock.release()
            raise BadInput(unwritable_message(self.path, exc)) from None
        return self

    def release(self) -> None:
        self.lock.release()

    def __enter__(self) -> AnnotatorLog:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()

    def _size(self) -> int:
        try:
            return self.path.stat().st_size
        except FileNotFoundError:
            return 0

    def record(self, instruction_id: str, space: str, nodes: Mapping[str, Sequence[str]], reviewed: bool,
               *, updated: str | None = None) -> AnnotatorRecord:
        """Durably append one full node map, whole or not at all: on any failure (`OSError`, Ctrl-C) the file is
        cut back to its length before the write and the error is raised."""
        if not self.lock.held:
            self.acquire()
        rec = AnnotatorRecord(instruction=str(instruction_id), space=space,
                              nodes={str(a): [str(s) for s in syms] for a, syms in nodes.items()},
                              reviewed=bool(reviewed), updated=updated or now_iso())
        rec.check_shape()
        line = jsonl_text([rec.to_json()]).encode("utf-8")
        if self._good_size is None or self._size() != self._good_size:
            # an earlier failed write whose cut-back failed too, or a change made outside: repair first
            self.repaired = repair_log(self.path) or self.repaired
            self._good_size = self._size()
        new_file = not self.path.exists()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o666)  # the umask applies
        try:
            start = os.fstat(fd).st_size
            try:
                view = memoryview(line)
                while view:
                    view = view[os.write(fd, view):]
                os.fsync(fd)
            except BaseException:
                with contextlib.suppress(OSError):  # freeing the fragment's blocks works on a full disk
                    os.ftruncate(fd, start)
                    os.fsync(fd)
                raise
            self._good_size = start + len(line)
        finally:
            os.close(fd)
        if new_file:
            fsync_dir(self.path.parent)
        return rec

    def compact(self) -> int:
        """Rewrite the log atomically with only the latest record per (instruction, space); returns lines kept."""
        if not self.lock.held:
            self.acquire()
        latest = self.latest()
        atomic_write_text(self.path, jsonl_text([r.to_json() for r in latest.values()]))
        self._good_size = self._size()
        return len(latest)

    # -- reading ---------------------------------------------------------------------------------------------
    def records(self) -> list[AnnotatorRecord]:
        """Every line, in file order, shape-checked (`BadInput` with file:line on the first bad line)."""
        from lpmtool.corpus.validate import read_jsonl

        if not self.path.exists():
            return []
        return [AnnotatorRecord.from_json(obj, where) for where, obj in read_jsonl(self.path, "annotator")]

    def latest(self) -> dict[tuple[str, str], AnnotatorRecord]:
        """The latest record per (instruction, space), in order of first appearance."""
        out: dict[tuple[str, str], AnnotatorRecord] = {}
        for rec in self.records():
            out[(rec.instruction, rec.space)] = rec
        return out


def unwritable_message(path: Path, exc: OSError) -> str:
    """One line for an annotator file that cannot be written (read-only or full folder, immutable file)."""
    why = exc.strerror or str(exc)
    if exc.errno == errno.ENOSPC:
        hint = "free some space on that disk and start again"
    else:
        hint = "make the folder writable, or copy the corpus somewhere you can write and open the copy"
    return f"cannot write {path.parent}/ ({why}): {hint}"


# -- recovery --------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class BadLine:
    """A line of an annotator file that is not a complete, well-formed record."""

    number: int
    raw: bytes
    why: str


def scan_log(path: str | os.PathLike[str]) -> tuple[list[tuple[str, dict]], list[BadLine], bool]:
    """Split an annotator file into its good records (``("file:line", obj)``, shape-checked) and its bad lines.

    The third value is False when the file does not end in a newline (a torn or unfinished last line).
    """
    from lpmtool.corpus.validate import _decode_line, display_path

    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return [], [], True
    shown = display_path(path)
    bom = b"\xef\xbb\xbf"  # a UTF-8 byte order mark (some editors write one): not part of the first record
    lines = (data[len(bom):] if data.startswith(bom) else data).split(b"\n")
    good: list[tuple[str, dict]] = []
    bad: list[BadLine] = []
    for i, raw in enumerate(lines, start=1):
        if not raw.strip():
            continue
        where = f"{shown}:{i}"
        last = i == len(lines)  # no newline after it
        try:
            obj = _decode_line(raw.decode("utf-8"))
            AnnotatorRecord.from_json(obj, where)
        except UnicodeDecodeError:
            bad.append(BadLine(i, raw, "not UTF-8"))
        except ValueError as exc:
            bad.append(BadLine(i, raw, "truncated" if last else f"bad JSON ({exc.args[0].split(':')[0]})"))
        except BadInput as exc:
            bad.append(BadLine(i, raw, str(exc).removeprefix(f"{where}: ")))
        else:
            good.append((where, obj))
    return good, bad, not data or data.endswith(b"\n")


def rejected_path(path: str | os.PathLike[str]) -> Path:
    path = Path(path)
    return path.with_name(path.name + REJECTED_SUFFIX)


def _describe(bad: Sequence[BadLine]) -> str:
    shown = ", ".join(f"{b.number} ({b.why})" for b in bad[:3])
    more = f" and {len(bad) - 3} more" if len(bad) > 3 else ""
    return f"line{'s' if len(bad) > 1 else ''} {shown}{more}"


def repair_log(path: str | os.PathLike[str]) -> str | None:
    """Move the bad lines of an annotator file to its ``.rejected`` side file and rewrite it atomically without
    them (the caller holds the writer lock); returns the notice, or None when the file was whole.

    A last record that only lacks its newline is kept (the newline is added). `OSError` when the folder cannot
    be written; the file is then unchanged.
    """
    path = Path(path)
    good, bad, ends_whole = scan_log(path)
    if not bad:
        if not ends_whole:
            with open(path, "ab") as fh:
                fh.write(b"\n")
                fh.flush()
                os.fsync(fh.fileno())
        return None
    side = rejected_path(path)
    with open(side, "ab") as fh:
        for b in bad:
            fh.write(b.raw + b"\n")
        fh.flush()
        os.fsync(fh.fileno())
    atomic_write_text(path, jsonl_text([obj for _, obj in good]))
    return f"{path.name}: moved {_describe(bad)} to {side.name}"


def read_log(path: str | os.PathLike[str]) -> tuple[list[tuple[str, dict]], str | None]:
    """The good records of an annotator file for a reader, and a notice when some lines were bad.

    Bad lines are moved out (`repair_log`) when the writer lock can be taken; when it cannot (an annotate holds
    it: it repaired the file when it opened it) or the folder is read-only, they are skipped in memory.
    """
    path = Path(path)
    good, bad, ends_whole = scan_log(path)
    if not bad:
        return good, None
    lock = WriterLock(path.with_suffix(".lock"), f"annotator file {path}")
    try:
        lock.acquire()
    except (BadInput, OSError):
        return good, f"{path.name}: skipped {_describe(bad)} (the file is in use or read-only; not changed)"
    try:
        notice = repair_log(path)
        good, _, _ = scan_log(path)
    except OSError as exc:
        return good, f"{path.name}: skipped {_describe(bad)} (could not move them: {exc.strerror or exc})"
    finally:
        lock.release()
    return good, notice


def resume_path(log_path: str | os.PathLike[str]) -> Path:
    """``annotators/<name>.resume.json``: where the annotator was (instruction, node, tab) when they left."""
    return Path(log_path).with_suffix(".resume.json")


def read_resume(log_path: str | os.PathLike[str]) -> dict | None:
    """The saved resume point, or None when there is none or it is unreadable (never an error)."""
    try:
        data = json.loads(resume_path(log_path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def write_resume(log_path: str | os.PathLike[str], point: Mapping[str, object]) -> None:
    atomic_write_text(resume_path(log_path), json.dumps(dict(point), ensure_ascii=False) + "\n")


def list_annotators(corpus_dir: str | os.PathLike[str]) -> list[str]:
    """Names of the annotator files in a corpus, alphabetically (the default merge order)."""
    d = Path(corpus_dir) / ANNOTATORS_DIR
    if not d.is_dir():
        return []
    return sorted(p.stem for p in d.glob("*.jsonl") if _NAME.match(p.stem))


__all__ = ["ANNOTATORS_DIR", "SPACES", "AnnotatorLog", "BadLine", "WriterLock", "annotator_path",
           "atomic_write_text", "check_annotator_name", "fsync_dir", "jsonl_text", "list_annotators", "now_iso",
           "read_log", "read_resume", "rejected_path", "repair_log", "resume_path", "scan_log", "unwritable_message", "write_resume"]
