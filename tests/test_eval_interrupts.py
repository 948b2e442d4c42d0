"""`lpmtool eval` under SIGINT and SIGTERM (issue 30.3): the previous run's files stay intact and unmixed, no
staging folder is left, no worker process outlives the command, one line says what happened, exit 130 / 143.

The run is the fake toolkit's (tests/experiments_support.py) with two joblib workers, started in a session of
its own so that every process it starts can be found afterwards; the signal is sent at a few points: once the
run's staging folder exists (nothing written yet), once the loky workers are busy in the sweep (each fit
there takes 120 s, so workers left behind by the command would still be found: with SIGTERM's default action,
as before, they were), and at three points where tests/eval_pause.py holds the run: experiment 2 in the main
process, the results half written, and the swap itself (`POINTS`)."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lpmtool.experiments.run_folder import RunFolder

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent


def _session_processes(sid: int) -> list[int]:
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == sid and fields[0] != "Z":  # (state, ppid, pgrp, session, ...)
            pids.append(int(entry.name))
    return pids


def _children(pid: int) -> list[int]:
    try:
        return [int(p) for p in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def _previous_run(out: Path) -> dict[str, bytes]:
    out.mkdir()
    files = {"results.json": b'{"previous": true}\n', "summary.md": b"# the previous run\n",
             "table1.md": b"| previous |\n"}
    for name, data in files.items():
        (out / name).write_bytes(data)
    return files


def _start(out: Path, pause: str | None = None, fit_s: float = 120) -> subprocess.Popen:
    env = dict(os.environ, LPMTOOL_TOOLKIT="experiments_support:FakeToolkit", LPMTOOL_FAKE_WORKER_FIT_S=str(fit_s),
               PYTHONPATH=os.pathsep.join([str(ROOT), str(TESTS)]))
    if pause:
        env["LPMTOOL_TEST_PAUSE"] = pause

    def child() -> None:  # a session of its own, and Ctrl-C's default (a background shell ignores SIGINT)
        os.setsid()
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    return subprocess.Popen([sys.executable, "-c", "import eval_pause; eval_pause.main()", "eval", "--quick",
                             "--jobs", "2", "--out", str(out), "--json"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, preexec_fn=child)


def _wait_for(condition, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if proc.poll() is not None:
            pytest.fail(f"eval ended (exit {proc.returncode}) before the point: {proc.stderr.read().decode()}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail("the point was never reached")
        time.sleep(0.02)


#: the five points: the staging folder made (nothing written); the loky workers busy in the sweep (each fit
#: there takes 120 s, so a worker left behind would still be found); experiment 2 in the main process (the
#: workers idle); the main results written into the staging folder; the swap (signals held off: the new run
#: lands whole, and the line says so)
POINTS = ("staging", "workers", "main", "writing", "swap")


def _reach(point: str, base: Path, proc: subprocess.Popen) -> None:
    if point == "staging":
        _wait_for(lambda: any(base.glob(".results.partial-*")), proc)
    elif point == "workers":
        _wait_for(lambda: len(_children(proc.pid)) >= 2, proc)  # the loky workers (and their resource tracker)
        time.sleep(1.5)  # ... given their first fits
    else:
        _wait_for((base / "marker").exists, proc)


def _check(signum: int, point: str, base: Path, proc: subprocess.Popen, before: dict[str, bytes]) -> None:
    sid = proc.pid
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(sid, signal.SIGKILL)
        pytest.fail("eval did not stop after the signal")
    deadline = time.monotonic() + 5
    while _session_processes(sid) and time.monotonic() < deadline:  # (exited processes being reaped)
        time.sleep(0.05)
    left = _session_processes(sid)
    if left:
        os.killpg(sid, signal.SIGKILL)
    assert left == [], f"processes left running: {left}"
    name = "SIGTERM" if signum == signal.SIGTERM else "SIGINT"
    assert proc.returncode == (143 if signum == signal.SIGTERM else 130), err.decode()
    lines = err.decode().strip().splitlines()
    assert lines[-1].startswith(f"lpmtool: stopped by {name}: its worker processes are stopped; "), lines[-1]
    after = {p.name: p.read_bytes() for p in (base / "results").iterdir()}
    if point == "swap":  # the new run, whole: its results and a finished summary, none of the previous files
        assert "holds the new run" in lines[-1]
        assert json.loads(after["results.json"]) != json.loads(before["results.json"])
        assert after["summary.md"] != before["summary.md"] and b"wall" in after["summary.md"]
        assert after.get("table1.md") != before["table1.md"]
    else:
        assert "keeps the previous run" in lines[-1]
        assert after == before  # intact and unmixed
    assert sorted(p.name for p in base.iterdir() if not p.name.startswith("marker")) == ["results"]  # no staging/old


@pytest.mark.parametrize("point", POINTS)
def test_an_interrupted_eval_leaves_the_previous_run_and_no_process(tmp_path, point):
    """One run stopped by SIGINT and one by SIGTERM at `point`, side by side (the test stays short)."""
    paused = point in ("main", "writing", "swap")
    runs = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        base = tmp_path / signum.name
        base.mkdir()
        before = _previous_run(base / "results")
        proc = _start(base / "results", f"{point}:{base / 'marker'}" if paused else None, fit_s=0 if paused else 120)
        runs.append((signum, base, proc, before))
    try:
        for signum, base, proc, _ in runs:
            _reach(point, base, proc)
            proc.send_signal(signum)
            (base / "marker.sent").write_text("")  # (the swap's pause waits for it: the signal is on its way)
    except BaseException:  # a run that never reached its point is not left running
        for _, _, proc, _ in runs:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
        raise
    for signum, base, proc, before in runs:
        _check(signum, point, base, proc, before)


def test_a_swap_cut_short_is_put_back_and_dead_stages_are_removed(tmp_path, monkeypatch):
    out = tmp_path / "results"
    aside = tmp_path / ".results.old-999999999"  # a pid that cannot be running
    aside.mkdir()
    (aside / "results.json").write_text("{}")
    (tmp_path / ".results.partial-999999999").mkdir()
    folder = RunFolder(out)
    assert (out / "results.json").read_text() == "{}" and not aside.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [folder.stage.name, "results"]
    (folder.stage / "results.json").write_text('{"new": 1}')
    folder.commit()
    assert (out / "results.json").read_text() == '{"new": 1}'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


def test_a_folder_of_other_files_is_not_replaced(tmp_path, monkeypatch):
    from lpmtool.errors import BadInput

    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "mine.txt").write_text("keep me")
    with pytest.raises(BadInput, match="holds files that are not an lpmtool eval run"):
        RunFolder(tmp_path / "notes")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(BadInput, match="is the working folder or above it"):
        RunFolder(Path("."))
    assert (tmp_path / "notes" / "mine.txt").read_text() == "keep me"
