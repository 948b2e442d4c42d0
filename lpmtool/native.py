"""Keeping third-party native output (PyBullet's ``b3Warning``, libpng's warnings) off stdout and out of errors.

C libraries print through the process's file descriptors, below Python's ``sys.stdout``: PyBullet writes its
warnings to fd 1, which would break ``--json`` output, and libpng writes "libpng error: ..." to fd 2 before the
caller's own one-line error. `native_output_to_stderr` points fd 1 at fd 2 around a native call (the text stays
visible, on stderr); `swallowed_stderr` sends fd 2 to a temporary file around a decode whose failure the caller
reports itself, and hands back what was written.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import threading
from collections.abc import Iterator

_lock = threading.RLock()  # the descriptors are process-wide: one redirection at a time


@contextlib.contextmanager
def native_output_to_stderr() -> Iterator[None]:
    """Within the block, whatever native code writes to fd 1 goes to fd 2 (Python's own prints too)."""
    with _lock:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
        try:
            saved = os.dup(1)
        except OSError:  # no fd 1 (a daemon): nothing to protect
            yield
            return
        try:
            os.dup2(2, 1)
            yield
        finally:
            with contextlib.suppress(Exception):
                sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)


@contextlib.contextmanager
def swallowed_stderr() -> Iterator[list[str]]:
    """Within the block, fd 2 goes to a temporary file; the list yielded receives its text afterwards."""
    captured: list[str] = []
    with _lock:
        with contextlib.suppress(Exception):
            sys.stderr.flush()
        try:
            saved = os.dup(2)
        except OSError:
            yield captured
            return
        with tempfile.TemporaryFile() as sink:
            try:
                os.dup2(sink.fileno(), 2)
                yield captured
            finally:
                with contextlib.suppress(Exception):
                    sys.stderr.flush()
                os.dup2(saved, 2)
                os.close(saved)
                sink.seek(0)
                captured.append(sink.read().decode("utf-8", "replace"))
