"""Off a terminal, long commands say what they do at least every `HEARTBEAT_S` seconds."""

from __future__ import annotations

import io
import sys
import time

from lpmtool.experiments.progress import Reporter, RichReporter
from lpmtool.heartbeat import Heartbeat, current_tasks


def test_a_silent_stretch_gets_a_line_naming_the_task(monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    with Heartbeat("eval", interval=0.2), Reporter().task("exp 1: sweep", 10) as advance:
        advance(3)
        time.sleep(0.7)
    lines = err.getvalue().splitlines()
    assert lines and all(line.startswith("lpmtool: eval: exp 1: sweep: 3/10 (") for line in lines)
    assert sys.stderr is err and current_tasks == []  # streams restored, task forgotten


def test_output_resets_the_clock(monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    with Heartbeat("train", interval=0.5):
        for _ in range(8):
            print("working", file=sys.stderr)
            time.sleep(0.1)
    assert "lpmtool: train:" not in err.getvalue()


def test_the_rich_reporter_off_a_terminal_prints_task_lines_and_counts(monkeypatch):
    from rich.console import Console

    out = io.StringIO()
    reporter = RichReporter(Console(file=out, force_terminal=False))
    with reporter, reporter.task("exp 3: SG fits", 4) as advance:
        advance(2)
        assert current_tasks[-1][:3] == ["exp 3: SG fits", 2, 4]
    assert "exp 3: SG fits: 4 done in" in out.getvalue()


def test_the_cli_wraps_long_commands_only(monkeypatch):
    from lpmtool import cli

    monkeypatch.setattr(sys, "stderr", io.StringIO())
    assert isinstance(cli._heartbeat(["eval", "--quick"]), Heartbeat)
    assert not isinstance(cli._heartbeat(["ground", "scene01", "x"]), Heartbeat)
    assert not isinstance(cli._heartbeat(["eval", "--help"]), Heartbeat)
