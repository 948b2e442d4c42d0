"""The notebooks execute headless and rebuild the tables and Figure 4 (from fake results, in seconds)."""

from __future__ import annotations

from pathlib import Path

import jupytext
from experiments_support import FakeToolkit
from nbclient import NotebookClient

from lpmtool.experiments import EvalSettings, run_eval, write_results

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
TESTS = Path(__file__).resolve().parent


def _execute(path: Path, cwd: Path) -> list[dict]:
    nb = jupytext.read(path)
    NotebookClient(nb, timeout=60, kernel_name="python3", resources={"metadata": {"path": str(cwd)}}).execute()
    return [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]


def _text(outputs: list[dict]) -> str:
    return "\n".join(str(o.get("data", {}).get("text/html", "")) + str(o.get("data", {}).get("text/markdown", ""))
                     for o in outputs)


def test_report_notebook_rebuilds_tables_and_figure_from_results(tmp_path, monkeypatch):
    results = run_eval(FakeToolkit((4, 5)), EvalSettings.quick_run(), jobs=1, with_scaling=True)
    write_results(results, tmp_path)
    monkeypatch.setenv("LPMTOOL_RESULTS", str(tmp_path / "results.json"))
    outputs = _execute(NOTEBOOKS / "experiments.py", tmp_path)
    assert not [o for o in outputs if o.get("output_type") == "error"]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) == 2  # Figure 4 and the scaling plot
    html = _text(outputs)
    assert "paper_T4_s" in html and "4.190" in html and "loaded from" in html


def test_report_notebook_runs_the_quick_protocol_itself(tmp_path, monkeypatch):
    monkeypatch.setenv("LPMTOOL_RUN", "1")
    monkeypatch.setenv("LPMTOOL_QUICK", "1")
    monkeypatch.setenv("LPMTOOL_JOBS", "1")
    monkeypatch.setenv("LPMTOOL_TOOLKIT", "experiments_support:FakeToolkit")
    monkeypatch.setenv("PYTHONPATH", str(TESTS))
    outputs = _execute(NOTEBOOKS / "experiments.py", tmp_path)
    assert not [o for o in outputs if o.get("output_type") == "error"]
    assert "run now (quick protocol)" in _text(outputs)


def test_report_notebook_shows_table4_and_the_frames(tmp_path, monkeypatch):
    from test_experiments_table4 import ArmToolkit

    results = run_eval(ArmToolkit((4, 5)), EvalSettings.quick_run(), jobs=1, with_execution=True)
    results.execution_frames = _png()
    results.notes.append("table4_frames.png: scene01-01 ('pick up the red ball'), adaptive perception")
    write_results(results, tmp_path)
    monkeypatch.setenv("LPMTOOL_RESULTS", str(tmp_path / "results.json"))
    outputs = _execute(NOTEBOOKS / "experiments.py", tmp_path)
    assert not [o for o in outputs if o.get("output_type") == "error"]
    text = _text(outputs)
    assert "success_rate" in text and "failures_grasp" in text and "**grasp**" in text
    assert "table4_frames.png: scene01-01" in text
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) == 2  # Figure 4 and the frames (no scaling study in these results)


def _png() -> bytes:
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (64, 16), (200, 120, 40)).save(buf, format="PNG")
    return buf.getvalue()
