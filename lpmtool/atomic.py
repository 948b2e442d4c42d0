"""Atomic, durable file writes: the package's one helper, shared by the corpus store (annotations, compacted
logs), the experiments (result tables and figures), the render and texture caches, the observation folders,
the shipped models and the pictures. (The model files of `lpmtool.dcg.io` and `lpmtool.perception.label`
still write their own temporary file and rename it.)

An interrupted run (Ctrl-C, a crash, kill -9, a full disk) never leaves a half-written file: each file is written
to a temporary file in the same directory, flushed and fsynced, then renamed over the target (``os.replace`` is
atomic on POSIX); the directory is fsynced so the rename survives a crash. On any failure the temporary file is
removed and the target keeps its old content.

File modes: `tempfile.mkstemp` creates 0600 files; the result gets the mode the target already had, or, for a
new file, what `open()` would have given it (0666 minus the umask, so 0644 under the usual umask 022).
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from pathlib import Path


def current_umask() -> int:
    """The process's umask, read without changing it where Linux allows (``/proc/self/status``)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)  # elsewhere: the only portable way is to set it and put it back
    os.umask(mask)
    return mask


def new_file_mode(path: str | os.PathLike[str]) -> int:
    """The permission bits a rewrite of `path` should have: its current ones, else 0666 & ~umask."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        return 0o666 & ~current_umask()


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write `data` to `path` atomically (temp file + fsync + rename), with the mode of `new_file_mode`."""
    return atomic_write_files({path: data})[0]


def atomic_write_files(files: dict[str | os.PathLike[str], bytes]) -> list[Path]:
    """Write several files so that none changes unless every one could be written: each goes to a temporary
    file beside its target first (fsynced); only when all are on disk are they renamed over their targets.
    A failure before the renames (a full disk) leaves every target as it was. Returns the paths."""
    temps: list[tuple[str, Path]] = []
    try:
        for target, data in files.items():
            path = Path(target)
            path.parent.mkdir(parents=True, exist_ok=True)
            mode = new_file_mode(path)
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            temps.append((tmp, path))
            with os.fdopen(fd, "wb") as fh:
                os.fchmod(fh.fileno(), mode)
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
        for tmp, path in temps:
            os.replace(tmp, path)
    except BaseException:
        for tmp, _ in temps:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        raise
    for directory in {path.parent for _, path in temps}:
        fsync_dir(directory)
    return [path for _, path in temps]


def check_output_file(path: str | os.PathLike[str], suffix: str, what: str, option: str) -> Path:
    """The one rule for a file a command is asked to write (``--png``, ``--gif``): its name ends in `suffix`, it is
    not a folder, and its folder exists (none is created). A one-line `BadInput` otherwise, checked before any
    work."""
    from lpmtool.errors import BadInput

    path = Path(path)
    if path.suffix.lower() != suffix:
        raise BadInput(f"{option} {path}: {what} is a {suffix[1:].upper()} file; give a name ending in {suffix}")
    if path.is_dir():
        raise BadInput(f"{option} {path}: is a folder; give a file name ending in {suffix}")
    parent = path.parent
    if not parent.is_dir():
        state = "is not a folder" if parent.exists() else "no such folder"
        raise BadInput(f"{option} {path}: {parent}: {state} (create it first)")
    return path


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write `text` (UTF-8) to `path` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def fsync_dir(directory: str | os.PathLike[str]) -> None:
    """fsync a directory so that a rename or a new file in it is durable (no-op where unsupported)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
