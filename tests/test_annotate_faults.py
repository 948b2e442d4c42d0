"""Breaking the machine under the annotation tool: a full disk during saves (a real tmpfs where this machine lets
us mount one, else a simulated ENOSPC), a read-only or full folder when the TUI opens, kill -9 in the middle of
saves, two instances, Ctrl-C; and the file modes of rewritten files. Nothing may be lost, no traceback, exit
codes as documented (docs/ANNOTATE.md)."""

from __future__ import annotations

import errno
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from annotate_support import FIXTURE, app_kwargs, latest, scenes

from lpmtool.annotate import create_app
from lpmtool.annotate.screens import ConfirmQuitScreen
from lpmtool.annotate_core import open_session
from lpmtool.atomic import atomic_write_text
from lpmtool.cli import main
from lpmtool.corpus import load_corpus
from lpmtool.corpus.store import AnnotatorLog, scan_log

ROOT = Path(__file__).resolve().parents[1]
SIZE = (120, 36)


def _mount_tmpfs(where: Path, options: str) -> bool:
    if os.geteuid() != 0 or not shutil.which("mount"):
        return False
    return subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)],
                          capture_output=True).returncode == 0


@pytest.fixture(params=["tmpfs", "simulated-ENOSPC"])
def small_disk(request, tmp_path):
    """An 8 MB tmpfs (a disk that really fills up), or None: the simulated ENOSPC. Both run where mounting is
    allowed (root, as here and in CI); elsewhere the tmpfs case is skipped and the simulated one still runs."""
    if request.param != "tmpfs":
        yield None
        return
    where = tmp_path / "disk"
    where.mkdir()
    mounted = _mount_tmpfs(where, "size=8m")
    if not mounted:
        pytest.skip("no tmpfs can be mounted here: the simulated ENOSPC case covers the disk-full path")
    yield where
    if mounted:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


def _fill(disk: Path) -> Path:
    """Fill the disk to the last byte (a filler file); delete the file to give the space back."""
    filler = disk / "filler"
    with open(filler, "wb", buffering=0) as fh:
        for chunk in (1 << 20, 1 << 16, 1 << 12, 1 << 8, 1):
            while True:
                try:
                    fh.write(b"\0" * chunk)
                except OSError as exc:
                    assert exc.errno == errno.ENOSPC
                    break
    return filler


class _SimulatedFullDisk:
    """os.write that writes half of what it is given and then fails with ENOSPC, as a filling disk does."""

    def __init__(self, monkeypatch):
        self.full = False
        real = os.write

        def write(fd, data):
            if self.full:
                if len(data) > 1:
                    return real(fd, bytes(data[: len(data) // 2]))
                raise OSError(errno.ENOSPC, "No space left on device")
            return real(fd, data)

        monkeypatch.setattr(os, "write", write)


def test_disk_full_during_saves_loses_nothing_and_never_tears_the_file(small_disk, tmp_path, monkeypatch):
    real_disk = small_disk is not None
    base = small_disk if real_disk else tmp_path
    corpus = base / "corpus"
    shutil.copytree(FIXTURE, corpus)
    objects = scenes(corpus).scene_objects
    s, _ = open_session(corpus, "alice", scene_objects=objects)
    s.toggle("fx01-01", "perceptual", "/", "cd:red")
    assert s.status.saved
    path = s.log_path
    if real_disk:
        filler = _fill(small_disk)
    else:
        sim = _SimulatedFullDisk(monkeypatch)
        sim.full = True
    symbols = ["cd:green", "cd:blue", "cd:white", "cd:yellow", "cd:orange", "gd:sphere", "gd:cuboid", "rd:left"]
    failed = 0
    for sym in symbols * 3:  # the log's last page fills up, then every save fails
        size_before = path.stat().st_size
        s.toggle("fx01-01", "perceptual", "/", sym)
        _, bad, whole = scan_log(path)
        assert bad == [] and whole, "a failed save left a torn line"
        if not s.status.saved:
            failed += 1
            assert path.stat().st_size == size_before  # cut back to the last whole record
            assert "No space left on device" in s.status.error and "pending" in s.status.error
    assert failed >= 10 and s.pending == 1
    wanted = dict(s.current("fx01-01", "perceptual").nodes)
    if real_disk:
        filler.unlink()
    else:
        sim.full = False
    s.toggle("fx01-02", "task", "/0/2", "object:o1")  # the next edit retries the pending one
    assert s.status.saved and s.pending == 0
    s.log.release()
    _, bad, whole = scan_log(path)
    assert bad == [] and whole
    s2, opened = open_session(corpus, "alice", scene_objects=objects)
    assert opened.repaired is None
    assert dict(s2.current("fx01-01", "perceptual").nodes) == wanted
    assert s2.symbols("fx01-02", "task", "/0/2")[-1] == "object:o1"
    s2.log.release()
    load_corpus(corpus, scene_objects=objects)  # validate/stats read the same file: whole


@pytest.mark.asyncio
async def test_quit_with_an_unsaved_edit_asks_then_retries_or_exits_1(tmp_path, monkeypatch):
    corpus = tmp_path / "corpus"
    shutil.copytree(FIXTURE, corpus)
    sim = _SimulatedFullDisk(monkeypatch)
    app = create_app(corpus, "alice", **app_kwargs(corpus))
    async with app.run_test(size=SIZE) as pilot:
        sim.full = True
        await pilot.press("x")  # clear / of fx01-01: the save fails
        assert "UNSAVED" in str(app.query_one("#status").render())
        await pilot.press("q")
        assert isinstance(app.screen, ConfirmQuitScreen)
        await pilot.press("escape")  # back to annotating: nothing lost
        assert not isinstance(app.screen, ConfirmQuitScreen) and app.session.pending == 1
        await pilot.press("ctrl+c", "r")  # Ctrl+C asks too; retrying on a full disk keeps asking
        assert isinstance(app.screen, ConfirmQuitScreen)
        sim.full = False
        await pilot.press("r")  # the disk has room again: saved, and the app quits
    assert app.return_code == 0
    assert latest(corpus, "alice")[("fx01-01", "perceptual")]["nodes"]["/"] == []

    app = create_app(corpus, "alice", **app_kwargs(corpus))
    async with app.run_test(size=SIZE) as pilot:
        sim.full = True
        await pilot.press("j", "x")
        await pilot.press("q", "d")  # quit anyway: exit code 1 and a message saying what was lost
    assert app.return_code == 1 and "1 unsaved edit(s)" in app.exit_message
    _, bad, whole = scan_log(corpus / "annotators" / "alice.jsonl")
    assert bad == [] and whole


def test_unwritable_or_full_annotators_folder_is_one_line_and_exit_2(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    shutil.copytree(FIXTURE, ro / "corpus")
    (ro / "corpus" / "annotators").mkdir()
    if _mount_tmpfs(ro / "corpus" / "annotators", "size=1m"):  # a read-only folder, even for root
        subprocess.run(["mount", "-o", "remount,ro", str(ro / "corpus" / "annotators")], check=True)
        unmount = [ro / "corpus" / "annotators"]
    else:
        if os.geteuid() == 0:
            pytest.skip("root without mount: no way to make a read-only folder here")
        os.chmod(ro / "corpus" / "annotators", 0o555)
        unmount = []
    try:
        assert main(["annotate", str(ro / "corpus"), "--annotator", "alice"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("lpmtool: error: cannot write ")
        assert "Read-only file system" in err or "Permission denied" in err
    finally:
        for d in unmount:
            subprocess.run(["umount", "-l", str(d)], capture_output=True)

    full = tmp_path / "full"
    full.mkdir()
    if not _mount_tmpfs(full, "size=2m"):
        pytest.skip("no tmpfs here for the full-disk case")
    try:
        shutil.copytree(FIXTURE, full / "corpus")
        _fill(full)
        assert main(["annotate", str(full / "corpus"), "--annotator", "alice"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "No space left on device" in err and "free some space" in err
    finally:
        subprocess.run(["umount", "-l", str(full)], capture_output=True)


def test_a_second_instance_from_the_command_line_is_one_line_and_exit_2(tmp_path, capsys):
    corpus = tmp_path / "corpus"
    shutil.copytree(FIXTURE, corpus)
    held = AnnotatorLog(corpus, "alice").acquire()
    try:
        assert main(["annotate", str(corpus), "--annotator", "alice"]) == 2
    finally:
        held.release()
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"is open in another lpmtool annotate (pid {os.getpid()})" in err


WRITER = textwrap.dedent("""
    import sys
    from lpmtool.corpus.store import AnnotatorLog
    log = AnnotatorLog({corpus!r}, "alice").acquire()
    nodes = {{"/": [f"cd:red{{i}}" for i in range(1000)]}}  # ~12 kB a record: kills land mid-write
    for k in range(100000):
        log.record(f"fx01-0{{k % 3 + 1}}", "perceptual", nodes, reviewed=False, updated=f"2026-01-01T00:00:{{k}}")
        print(k, flush=True)
""")


def test_kill_9_in_the_middle_of_saves_keeps_every_completed_record(tmp_path):
    corpus = tmp_path / "corpus"
    shutil.copytree(FIXTURE, corpus)
    for attempt in range(2):
        proc = subprocess.Popen([sys.executable, "-c", WRITER.format(corpus=str(corpus))], stdout=subprocess.PIPE,
                                text=True, cwd=ROOT)
        done = [proc.stdout.readline() for _ in range(5 + 3 * attempt)]
        os.kill(proc.pid, signal.SIGKILL)
        rest = proc.stdout.read()
        proc.wait(timeout=30)
        confirmed = len([x for x in done + rest.splitlines() if x.strip()])
        log = AnnotatorLog(corpus, "alice").acquire()  # the next annotate: a torn tail is moved aside
        try:
            records = log.records()
        finally:
            log.release()
        ours = [r for r in records if r.updated.startswith("2026-01-01")]
        assert len(ours) >= confirmed  # every record whose write returned is there, whole
        _, bad, whole = scan_log(log.path)
        assert bad == [] and whole
        (corpus / "annotators" / "alice.jsonl").unlink()


def _interrupt(args: list[str], ready: str) -> subprocess.CompletedProcess:
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.PIPE, text=True,
                            cwd=ROOT)
    line = proc.stdout.readline()
    assert ready in line, proc.stderr.read()
    time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    return subprocess.CompletedProcess(args, proc.returncode, out, err)


NAP = textwrap.dedent("""
    import time, sys
    import typer
    import lpmtool.cli as cli

    def nap():
        print("napping", flush=True)
        time.sleep(60)

    cli.app.command("nap")(nap)
    sys.argv = ["lpmtool", "nap"]
    cli.main()  # the console script's path: exits with the code
""")


def test_ctrl_c_exits_130_with_one_line(tmp_path):
    done = _interrupt([sys.executable, "-c", NAP], "napping")
    assert done.returncode == 130
    assert done.stderr.strip() == "lpmtool: interrupted" and "Traceback" not in done.stderr


def test_rewritten_files_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        path = atomic_write_text(tmp_path / "results.md", "x\n")
        assert oct(path.stat().st_mode & 0o777) == "0o644"
        os.chmod(path, 0o640)
        atomic_write_text(path, "y\n")  # a rewrite keeps the file's mode
        assert oct(path.stat().st_mode & 0o777) == "0o640"
        os.umask(0o027)
        assert oct(atomic_write_text(tmp_path / "new.md", "z\n").stat().st_mode & 0o777) == "0o640"
    finally:
        os.umask(old)


def test_corpus_load_moves_a_bad_line_aside_with_a_notice(tmp_path, caplog):
    corpus = tmp_path / "corpus"
    shutil.copytree(FIXTURE, corpus)
    objects = scenes(corpus).scene_objects
    s, _ = open_session(corpus, "alice", scene_objects=objects)
    s.toggle("fx01-01", "perceptual", "/", "cd:green")
    s.toggle("fx01-02", "perceptual", "/", "cd:green")
    s.log.release()
    path = corpus / "annotators" / "alice.jsonl"
    first, second = path.read_text().splitlines()
    path.write_text(f'{first}\n{{"instruction": "fx01-0\n{second}\n')  # the file the issue found after a full disk
    with caplog.at_level("WARNING", logger="lpmtool.corpus"):
        merged = load_corpus(corpus, scene_objects=objects)  # corpus validate / stats load this way
    assert "cd:green" in merged["fx01-02"].perceptual["/"]
    assert "alice.jsonl: moved line 2 (bad JSON" in caplog.text and "alice.jsonl.rejected" in caplog.text
    assert (corpus / "annotators" / "alice.jsonl.rejected").read_text() == '{"instruction": "fx01-0\n'
    assert path.read_text() == f"{first}\n{second}\n"


def test_an_immutable_annotator_file_is_one_line_and_exit_2(tmp_path, capsys):
    corpus = tmp_path / "corpus"
    shutil.copytree(FIXTURE, corpus)
    with AnnotatorLog(corpus, "alice") as log:
        log.record("fx01-01", "perceptual", {"/": []}, reviewed=False)
    if subprocess.run(["chattr", "+i", str(log.path)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i is not allowed here")
    try:
        assert main(["annotate", str(corpus), "--annotator", "alice"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "cannot write" in err and "Operation not permitted" in err
    finally:
        subprocess.run(["chattr", "-i", str(log.path)], capture_output=True)


def _read_until(fd: int, marker: bytes | None, timeout: float) -> bytes:
    import select

    out, end = b"", time.monotonic() + timeout
    while time.monotonic() < end:
        ready, _, _ = select.select([fd], [], [], 0.1)
        if ready:
            try:
                data = os.read(fd, 65536)
            except OSError:  # the child closed the terminal
                break
            if not data:
                break
            out += data
            if marker is not None and marker in out:
                break
    return out


@pytest.mark.parametrize(("signum", "code", "said"), [(signal.SIGINT, 130, b"lpmtool: interrupted"),
                                                      (signal.SIGTERM, 143, b"lpmtool: terminated")])
def test_a_signal_to_the_tui_in_a_terminal_saves_restores_the_terminal_and_exits_128_plus_it(tmp_path, signum,
                                                                                          code, said):
    import fcntl
    import pty
    import struct
    import termios

    corpus = tmp_path / "corpus"
    shutil.copytree(FIXTURE, corpus)
    args = [str(Path(sys.executable).with_name("lpmtool")), "annotate", str(corpus), "--annotator", "alice",
            "--objects", str(corpus / "objects.json")]
    pid, fd = pty.fork()
    if pid == 0:  # the child: lpmtool annotate in a 120x36 terminal
        fcntl.ioctl(0, termios.TIOCSWINSZ, struct.pack("HHHH", 36, 120, 0, 0))
        os.environ.update(TERM="xterm-256color", COLUMNS="120", LINES="36")  # (pytest's own size is 80 wide)
        os.execv(args[0], args)
    try:
        assert b"pick up the blue cube" in _read_until(fd, b"pick up the blue cube", 60)  # fx01-01 shown
        os.write(fd, b"x")  # clear / of fx01-01: saved at once
        log = corpus / "annotators" / "alice.jsonl"
        for _ in range(200):
            _read_until(fd, None, 0.1)  # keep the terminal drained
            if log.exists() and log.stat().st_size:
                break
        os.kill(pid, signum)
        tail = _read_until(fd, None, 30)
    finally:
        done, status = os.waitpid(pid, os.WNOHANG)
        if not done:
            os.kill(pid, signal.SIGKILL)
            _, status = os.waitpid(pid, 0)
        os.close(fd)
    assert os.waitstatus_to_exitcode(status) == code
    assert said in tail and b"Traceback" not in tail
    # the terminal is given back: out of the alternate screen, the cursor shown, mouse reporting off
    assert tail.rfind(b"\x1b[?1049l") > tail.rfind(b"\x1b[?1049h") and b"\x1b[?25h" in tail
    assert b"\x1b[?1000l" in tail
    assert latest(corpus, "alice")[("fx01-01", "perceptual")]["nodes"]["/"] == []
    assert AnnotatorLog(corpus, "alice").acquire().release() is None  # the lock died with the app


def test_without_a_terminal_a_bad_corpus_is_one_line_and_exit_2(tmp_path, capsys):
    """No terminal to show an error screen on (nor a person to press q): the error line and exit 2, at once."""
    assert main(["annotate", str(tmp_path / "missing")]) == 2  # before the TUI starts
    assert capsys.readouterr().err == f"lpmtool: error: {tmp_path / 'missing'}: no such corpus folder\n"
    (tmp_path / "empty").mkdir()  # a folder that only open_session, inside the app, finds wrong
    done = subprocess.run([str(Path(sys.executable).with_name("lpmtool")), "annotate", str(tmp_path / "empty")],
                          stdin=subprocess.DEVNULL, capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert f"lpmtool: error: {tmp_path / 'empty'}: not a corpus directory" in done.stderr.splitlines()[-1]


@pytest.mark.asyncio
async def test_sighup_saves_the_pending_edit_and_ends_the_app_with_129(tmp_path, monkeypatch):
    """A hang-up (the terminal window closed) ends the app like a quit: the pending edit gets its retry, the
    resume point is written, exit code 128 + 1 (the terminal restoring itself is the path SIGTERM's test shows)."""
    corpus = tmp_path / "corpus"
    shutil.copytree(FIXTURE, corpus)
    app = create_app(corpus, "alice", **app_kwargs(corpus))
    ignore = signal.signal(signal.SIGHUP, lambda *_: None)  # without the app's handler, pytest would die here
    try:
        await _hang_up_with_a_pending_edit(app, monkeypatch)
    finally:
        signal.signal(signal.SIGHUP, ignore)
    assert app.return_code == 129 and app.exit_message is None
    assert latest(corpus, "alice")[("fx01-01", "perceptual")]["nodes"]["/"] == []
    assert (corpus / "annotators" / "alice.resume.json").exists()


async def _hang_up_with_a_pending_edit(app, monkeypatch) -> None:
    async with app.run_test(size=(120, 36)) as pilot:
        disk = _SimulatedFullDisk(monkeypatch)
        disk.full = True
        await pilot.press("x")  # refused by the disk: pending
        assert app.session.pending == 1
        disk.full = False
        os.kill(os.getpid(), signal.SIGHUP)
        await pilot.pause(0.2)
