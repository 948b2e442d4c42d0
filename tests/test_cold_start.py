"""What a cold `lpmtool ground` imports: only what the chain needs (no NLTK taggers and corpus readers, no
Dash/plotly of Open3D's viewer, no Textual, no simulator); NLTK stays whole for code that asks for more."""

from __future__ import annotations

import subprocess
import sys

UNWANTED = ("nltk.tag", "nltk.chunk", "nltk.classify", "nltk.corpus", "dash", "plotly", "flask", "textual",
            "pybullet", "lpmtool.experiments", "lpmtool.annotate", "sklearn", "scipy")


def _modules_after(code: str) -> set[str]:
    out = subprocess.run([sys.executable, "-c", code + "; import sys; print('\\n'.join(sys.modules))"],
                         capture_output=True, text=True, check=True).stdout
    return set(out.split())


def test_the_ground_command_imports_only_the_chain():
    loaded = _modules_after("import lpmtool.cli, lpmtool.commands.models, lpmtool.grounder, lpmtool.observation_io, "
                            "lpmtool.perception, lpmtool.picture; from lpmtool.o3d import open3d; open3d()")
    assert "nltk.grammar" in loaded and "open3d" in loaded
    bad = sorted(m for m in loaded if m in UNWANTED or m.startswith(tuple(u + "." for u in UNWANTED)))
    assert bad == []


def test_loading_and_running_the_trained_models_imports_no_scikit_learn(tmp_path):
    """The label network predicts with numpy (`perception.label.Network`) and the DCG factors score with numpy:
    scikit-learn and SciPy (about 1 s of imports) are for training only."""
    code = ("import numpy as np; from lpmtool.perception.label import LabelClassifier, Network, features; "
            "net = Network([np.ones((4, 3), np.float32), np.ones((3, 2), np.float32)], "
            "[np.zeros(3, np.float32), np.zeros(2, np.float32)], ['a', 'b']); "
            "assert net.predict_proba(np.ones((2, 4), np.float32)).shape == (2, 2); "
            "from lpmtool.dcg.factor import LogLinearFactor; import lpmtool.models.sg, lpmtool.models.lpm")
    loaded = _modules_after(code)
    assert not [m for m in loaded if m.split(".")[0] in ("sklearn", "scipy")]


def test_nltk_is_whole_when_asked_for():
    code = ("import lpmtool.language, nltk; from nltk.metrics.agreement import AnnotationTask; "
            "assert nltk.word_tokenize and nltk.Tree is nltk.tree.Tree and nltk.CFG is nltk.grammar.CFG; "
            "assert lpmtool.language.parse_phrases('pick up the green cup').text == 'pick up the green cup'")
    assert "nltk.tag" in _modules_after(code)


def test_open3d_in_a_notebook_prints_no_banner_and_loads_no_dash():
    """In Jupyter, Open3D prints "Enabling Open3D WebVisualizer" and its viewer imports Dash (whose comm target
    Jupyter then reports missing); lpmtool's import of Open3D does neither."""
    code = ("import builtins, sys\n"
            "class ZMQInteractiveShell: pass\n"
            "builtins.get_ipython = lambda: ZMQInteractiveShell()\n"
            "from lpmtool.o3d import open3d\n"
            "o3d = open3d()\n"
            "assert 'dash' not in sys.modules and 'plotly' not in sys.modules\n"
            "assert callable(o3d.visualization.draw_plotly)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "WebVisualizer" not in done.stdout + done.stderr and "Jupyter" not in done.stdout
