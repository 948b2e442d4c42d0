"""`lpmtool perceive` and `lpmtool perception`: bad input exits 2 with one line; a real scene prints JSON."""

from __future__ import annotations

import json

import pytest

from lpmtool.cli import main


@pytest.mark.parametrize("argv, message", [
    (["perceive", "scene01"], "exactly one of --complete or --symbols"),
    (["perceive", "scene01", "--complete", "--symbols", "cd:red"], "exactly one of"),
    (["perceive", "scene01", "--symbols", "gd:spehre"], "did you mean 'gd:sphere'"),
    (["perceive", "scene01", "--symbols", "rd:left|cd:red"], "outside the five families"),
    (["perceive", "scene01", "--symbols", ","], "no perceptual symbol"),
    (["perceive", "nosuchscene", "--complete"], "unknown scene"),
])
def test_bad_input_exits_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


@pytest.mark.slow
def test_perceive_a_scene_as_json(capsys):
    assert main(["perceive", "scene01", "--symbols", "pd:6dof|gd:sphere,cd:red", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"objects", "timings", "candidates"} <= set(out)
    assert out["timings"]["total_s"] >= out["timings"]["segmentation_s"] > 0
    assert out["objects"], "scene01 has red or spherical objects"
    for o in out["objects"]:
        props = o["properties"]
        assert props.get("color") == "red" or props.get("geometry") == "sphere"
