"""`lpmtool eval` end to end on the fake toolkit (plugged in with LPMTOOL_TOOLKIT), and its bad-input errors."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from lpmtool.cli import main

TESTS = Path(__file__).resolve().parent


@pytest.fixture
def fake_toolkit(monkeypatch):
    monkeypatch.setenv("LPMTOOL_TOOLKIT", "experiments_support:FakeToolkit")


def test_eval_quick_writes_every_table(fake_toolkit, tmp_path, capsys):
    out = tmp_path / "results"
    assert main(["eval", "--quick", "--jobs", "1", "--out", str(out), "--scaling"]) == 0
    assert {"table1.md", "table2.csv", "table3.csv", "figure4.png", "summary.md", "results.json", "scaling.png",
            "exp1_accuracy.csv"} <= {p.name for p in out.iterdir()}
    assert "perception ratio" in capsys.readouterr().out
    t3 = pd.read_csv(out / "table3.csv")
    assert list(t3["type"]) == ["adaptive", "complete", "ratio"]


def test_summary_wall_time_covers_the_whole_command(fake_toolkit, tmp_path, capsys):
    assert main(["eval", "--quick", "--jobs", "1", "--out", str(tmp_path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    saved = json.loads((tmp_path / "results.json").read_text())
    command = saved["command"]
    assert command["wall_s"] == doc["wall_time_s"] >= saved["wall_time_s"] > 0  # the experiments are a part
    assert command["cpu_s"] > 0 and set(command["parts_s"]) == {"full space"} and len(command["load_average"]) == 2
    summary = (tmp_path / "summary.md").read_text()
    assert f"- Wall time: {command['wall_s']:.1f} s" in summary and "for the whole command (full space" in summary
    assert "- Of which the experiments of this space:" in summary and "CPU time" in summary


def test_eval_json_reports_the_headline(fake_toolkit, tmp_path, capsys):
    assert main(["eval", "--quick", "--jobs", "1", "--out", str(tmp_path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"perception_ratio", "sg_ratio", "lpm_loo_accuracy"} <= set(doc["headline"])
    assert "table1.csv" in doc["files"]


def test_out_must_be_a_folder(fake_toolkit, tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["eval", "--quick", "--out", str(f)]) == 2
    err = capsys.readouterr().err
    assert "not a folder" in err and len(err.strip().splitlines()) == 1


def test_bad_toolkit_and_bad_jobs_are_one_line_errors(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("LPMTOOL_TOOLKIT", "no_such_module:X")
    assert main(["eval", "--quick", "--out", str(tmp_path)]) == 2
    assert "cannot load" in capsys.readouterr().err
    monkeypatch.setenv("LPMTOOL_TOOLKIT", "experiments_support:FakeToolkit")
    assert main(["eval", "--quick", "--jobs", "0", "--out", str(tmp_path)]) == 2
    assert "--jobs" in capsys.readouterr().err


def test_eval_never_loads_textual(tmp_path):
    import subprocess
    import sys

    code = ("import sys, lpmtool.cli, lpmtool.experiments, lpmtool.experiments.runner; "
            "assert 'textual' not in sys.modules, 'textual loaded'")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=tmp_path)
