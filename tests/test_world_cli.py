"""`lpmtool scenes ...` and the half-block preview."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lpmtool.cli import main
from lpmtool.world import generate_spec, write_spec
from lpmtool.world.preview import UPPER_HALF, half_block_lines


def test_list_json(capsys):
    assert main(["scenes", "list", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [s["id"] for s in out["scenes"]][:2] == ["scene01", "scene02"]
    assert all(15 <= s["complexity"] <= 20 for s in out["scenes"])


def test_unknown_scene_exits_2(capsys):
    assert main(["scenes", "show", "scene99"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown scene 'scene99'" in err


@pytest.fixture
def scenes_home(tmp_path, monkeypatch):
    monkeypatch.setenv("LPMTOOL_SCENES", str(tmp_path / "scenes"))
    monkeypatch.setenv("LPMTOOL_CACHE", str(tmp_path / "cache"))
    spec = generate_spec(5, seed=3, scene_id="scene01", check_visibility=False)
    write_spec(spec)
    return tmp_path


def test_render_and_show_png(scenes_home, capsys):
    assert main(["scenes", "render", "scene01", "--json"]) == 0
    render = json.loads(capsys.readouterr().out)["renders"][0]
    assert render["id"] == "scene01" and not render["cached"]
    assert main(["scenes", "render", "--all", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["renders"][0]["cached"]
    png = scenes_home / "show.png"
    assert main(["scenes", "show", "scene01", "--png", str(png)]) == 0
    import cv2

    img = cv2.imread(str(png))
    assert img.shape == (960, 1280, 3)
    assert main(["scenes", "show", "scene01", "--width", "40"]) == 0
    out = capsys.readouterr().out
    assert "o1" in out and "scene01: 5 objects" in out


def test_generate_rejects_a_negative_seed(capsys):
    # Generating the 10 scenes takes ~15 s; its reproducibility is checked by the committed files being the
    # canonical output (test_world_spec) and by `lpmtool scenes generate --out DIR` + diff (scenes/README.md).
    assert main(["scenes", "generate", "--seed", "-1"]) == 2
    assert "--seed must be non-negative" in capsys.readouterr().err


def test_half_block_lines_with_labels():
    rgb = np.zeros((40, 80, 3), np.uint8)
    rgb[:, :40] = (255, 0, 0)
    lines = half_block_lines(rgb, width=20, labels={"o7": (60.0, 20.0)})
    assert len(lines) == 5  # 40×80 pixels at 20 cells wide: 10 pixel rows, two per line
    assert all(len(line.plain) == 20 for line in lines)
    assert any("o7" in line.plain for line in lines)
    first = lines[0]
    assert first.plain[0] == UPPER_HALF
    style = first.spans[0].style
    assert style.color.triplet == (255, 0, 0) and style.bgcolor.triplet == (255, 0, 0)


def test_preview_module_stays_free_of_textual():
    import subprocess
    import sys

    code = "import sys, lpmtool.world.preview, lpmtool.world; assert 'textual' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)
