"""`lpmtool eval` held at one point so that tests/test_eval_interrupts.py can signal it there:
``python -c "import eval_pause; eval_pause.main()" eval ...`` with ``LPMTOOL_TEST_PAUSE=<point>:<marker file>``.

At the point the process writes the marker file, then sleeps (a signal ends the sleep as it would end the work
there; in the swap, where eval holds SIGINT and SIGTERM off, it waits for ``<marker>.sent``, which the test writes
once it has sent the signal, and the signal lands after the swap):

- ``main``: experiment 2's timings, in the main process, after the sweep's workers have run;
- ``writing``: the main results written into the staging folder, the summary not yet finished;
- ``swap``: inside `RunFolder.commit`, the previous run renamed aside and the new one renamed in.
"""

from __future__ import annotations

import functools
import os
import sys
import time
from pathlib import Path


def _paused(marker: str, seconds: float, fn, *, before: bool = True):
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        if not before:
            out = fn(*args, **kwargs)
        Path(marker).write_text(str(os.getpid()))
        time.sleep(seconds)
        return fn(*args, **kwargs) if before else out
    return wrapper


def install(spec: str) -> None:
    point, marker = spec.split(":", 1)
    if point == "main":
        from lpmtool.experiments import exp2_perception

        exp2_perception.run_perception = _paused(marker, 120, exp2_perception.run_perception)
    elif point == "writing":
        import lpmtool.experiments

        lpmtool.experiments.write_results = _paused(marker, 120, lpmtool.experiments.write_results, before=False)
    elif point == "swap":
        from lpmtool.experiments import run_folder

        real = run_folder.fsync_dir

        def fsync_dir(path):  # commit's second call (the parent folder): both renames done, signals held off
            if sys._getframe(1).f_code.co_name == "commit" and ".partial-" not in Path(path).name:
                Path(marker).write_text(str(os.getpid()))
                sent = Path(f"{marker}.sent")  # the test writes it once it has sent the signal
                deadline = time.monotonic() + 60
                while not sent.exists() and time.monotonic() < deadline:
                    time.sleep(0.02)
            return real(path)

        run_folder.fsync_dir = fsync_dir
    else:
        raise ValueError(point)


def main() -> None:
    from lpmtool.cli import main as cli_main

    if os.environ.get("LPMTOOL_TEST_PAUSE"):
        install(os.environ["LPMTOOL_TEST_PAUSE"])
    sys.argv = ["lpmtool", *sys.argv[1:]]
    cli_main()
