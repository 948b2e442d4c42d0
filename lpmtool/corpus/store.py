"""Durable storage for the corpus: atomic rewrites, the annotators' append-only logs, and their writer lock.

Why these three:

- `atomic_write_text` replaces a whole file (the committed corpus, a compacted log) so that a reader or a crash
  sees either the old or the new content, never half of it: temp file in the same directory, fsync, `os.replace`,
  fsync of the directory (so the rename itself survives a power cut).
- `AnnotatorLog` is the file one annotator's corrections live in (``annotators/<name>.jsonl``): one full node map
  per (instruction, space) per line, appended and fsynced as soon as the annotator saves, so a crash loses at
  most the record being written. The latest line for an (instruction, space) wins; `compact()` rewrites the file
  atomically with only the latest lines.
- `WriterLock` (``annotators/<name>.lock``, `fcntl.flock`) keeps a second `lpmtool annotate` from interleaving
  appends to the same log. The lock dies with its process, so a crash never leaves a stale lock.

A torn last line (a crash in the middle of `record`) has no trailing newline and is not valid JSON. Readers report
it as ``file:line: truncated line`` (loading never half-succeeds silently); the writer, who holds the lock,
drops it when it opens the log (`AnnotatorLog.acquire`) and says so in `repaired`.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import re
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import IO

from lpmtool.atomic import atomic_write_text, fsync_dir
from lpmtool.corpus.records import SPACES, AnnotatorRecord
from lpmtool.errors import BadInput

ANNOTATORS_DIR = "annotators"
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
    it). `record` validates the node map's shape, not its symbols: the caller (the TUI) edits maps that the
    corpus loader validated, and `load_corpus` re-validates everything on the next load.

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
        self.repaired: str | None = None  # what acquire() dropped from a torn tail, if anything

    # -- writing ---------------------------------------------------------------------------------------------
    def acquire(self) -> AnnotatorLog:
        self.lock.acquire()
        self._repair_tail()
        return self

    def release(self) -> None:
        self.lock.release()

    def __enter__(self) -> AnnotatorLog:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()

    def record(self, instruction_id: str, space: str, nodes: Mapping[str, Sequence[str]], reviewed: bool,
               *, updated: str | None = None) -> AnnotatorRecord:
        """Durably append one full node map (open 'a', write one line, flush, fsync)."""
        if not self.lock.held:
            self.acquire()
        rec = AnnotatorRecord(instruction=str(instruction_id), space=space,
                              nodes={str(a): [str(s) for s in syms] for a, syms in nodes.items()},
                              reviewed=bool(reviewed), updated=updated or now_iso())
        rec.check_shape()
        new_file = not self.path.exists()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "a", encoding="utf-8", newline="\n") as fh:
            fh.write(jsonl_text([rec.to_json()]))
            fh.flush()
            os.fsync(fh.fileno())
        if new_file:
            fsync_dir(self.path.parent)
        return rec

    def compact(self) -> int:
        """Rewrite the log atomically with only the latest record per (instruction, space); returns lines kept."""
        if not self.lock.held:
            self.acquire()
        latest = self.latest()
        atomic_write_text(self.path, jsonl_text([r.to_json() for r in latest.values()]))
        return len(latest)

    def _repair_tail(self) -> None:
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        if not data or data.endswith(b"\n"):
            return
        cut = data.rfind(b"\n") + 1
        tail = data[cut:]
        try:
            json.loads(tail)
        except ValueError:
            self.repaired = f"dropped a truncated last line ({len(tail)} bytes) left by an interrupted save"
            atomic_write_text(self.path, data[:cut].decode("utf-8", errors="replace"))
            return
        # a complete record that only lacks its newline: keep it
        with open(self.path, "a", encoding="utf-8") as fh:
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())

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


def list_annotators(corpus_dir: str | os.PathLike[str]) -> list[str]:
    """Names of the annotator files in a corpus, alphabetically (the default merge order)."""
    d = Path(corpus_dir) / ANNOTATORS_DIR
    if not d.is_dir():
        return []
    return sorted(p.stem for p in d.glob("*.jsonl") if _NAME.match(p.stem))


__all__ = ["ANNOTATORS_DIR", "SPACES", "AnnotatorLog", "WriterLock", "annotator_path", "atomic_write_text",
           "check_annotator_name", "fsync_dir", "jsonl_text", "list_annotators", "now_iso"]
