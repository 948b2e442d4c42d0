"""`lpmtool shell`: instructions on standard input, session commands, bad lines that do not end the session;
the picture of an answer (`lpmtool.picture`, `ground --png`, `:png`)."""

from __future__ import annotations

import io
import json
import struct

import numpy as np
import pytest
from chain_support import small_grounder

from lpmtool.cli import main
from lpmtool.commands.shell import Session

pytestmark = pytest.mark.slow


def png_size(path) -> tuple[int, int]:
    """(width, height) from a PNG's signature and IHDR chunk; fails on anything that is not a PNG."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG signature"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def run(lines: list[str], **kwargs) -> tuple[Session, list[str], list[str]]:
    out, err = [], []
    session = Session(small_grounder(), out=out.append, err=err.append, **kwargs)
    for line in lines:
        if not session.handle(line):
            break
    return session, out, err


def test_a_script_of_instructions_and_session_commands(tmp_path):
    png = tmp_path / "answer.png"
    session, out, err = run([
        ":scene scene01", "pick up the green cup", "", "# a comment", "pick up the purple ball", ":frobnicate",
        ":complete", "pick up the soccer ball", f":png {png}", ":json", ":quit", "pick up the green cup"])
    text = "\n".join(out)
    assert "constraint:pick(" in text and "status        grounded" in text
    assert "world model   complete:" in text  # :complete took effect
    # each bad line: one line on stderr naming the problem; the session went on
    assert len(err) == 2 and "unknown word 'purple'" in err[0] and "':frobnicate'" in err[1]
    assert session.bad_lines == 2
    answer = json.loads(out[-1])  # :json, and nothing after :quit
    assert answer["text"] == "pick up the soccer ball" and answer["mode"] == "complete"
    assert answer["status"] == "grounded" and answer["constraints"]
    # the ids printed are world-model ids with their matched true ids: c11 (o12)
    assert all(o["true_id"] is None or o["true_id"].startswith("o") for o in answer["objects"])
    assert any(o["true_id"] for o in answer["objects"])
    obs = session.observation
    assert png_size(png) == (obs.rgb.shape[1], obs.rgb.shape[0])


def test_json_mode_answers_every_line_with_one_json_object():
    session, out, err = run(["pick up the green cup", ":scene scene01", "pick up the green cup",
                             "pick up the", ":adaptive"], as_json=True)
    objects = [json.loads(line) for line in out]
    assert len(objects) == 5  # the error lines too, so a script stays in step with its input
    assert "no scene yet" in objects[0]["error"]
    assert objects[1] == {"scene": "scene01", "true_scene": "scene01"}
    assert objects[2]["status"] == "grounded" and objects[2]["timings"]["shell_s"] > 0
    assert "error" in objects[3] and objects[4] == {"mode": "adaptive"}
    assert len(err) == 2


def test_png_and_json_need_an_answer_first():
    session, out, err = run([":scene scene01", ":png x.png", ":json", ":scene nosuchscene", ":scene"])
    assert session.bad_lines == 4 and len(err) == 4
    assert "ground an instruction first" in err[0] and "ground an instruction first" in err[1]
    assert "nosuchscene" in err[2]


def test_the_command_reads_standard_input(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("LPMTOOL_MODELS", str(tmp_path))  # no staleness note about the checkout's models/
    monkeypatch.setattr("lpmtool.shipped.models_folder", lambda *a, **k: tmp_path)  # (it holds no models)
    grounder = small_grounder()  # built before Grounder is replaced (it uses Grounder.of)
    monkeypatch.setattr("lpmtool.grounder.Grounder", lambda *a, **k: grounder)
    monkeypatch.setattr("sys.stdin", io.StringIO("pick up the green cup\npick up the gren cup\n"
                                                 "put the green cube on the right near the biggest white cylinder\n"))
    code = main(["shell", "scene01"])
    captured = capsys.readouterr()
    assert code == 2  # a bad line in a script
    assert captured.out.count("status        ") == 2
    assert captured.err.strip().splitlines() == [
        "lpmtool: error: unknown word 'gren'; did you mean 'green', 'red', 'get'?"]  # the shell reads the extended grammar
    assert "lpmtool>" not in captured.out  # no prompt when not on a terminal


def test_an_unknown_scene_fails_before_loading_models(monkeypatch, capsys):
    def no_models(*args, **kwargs):
        raise AssertionError("models loaded before the scene was checked")

    monkeypatch.setattr("lpmtool.grounder.Grounder", no_models)
    assert main(["shell", "nosuchscene"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_the_picture_outlines_labels_and_highlights(tmp_path):
    from lpmtool import picture

    g = small_grounder()
    obs = g.observation("scene01")
    result = g.ground("scene01", "put the green cube on the right near the biggest white cylinder")
    image = picture.render(result, obs)
    assert image.shape == obs.rgb.shape and image.dtype == np.uint8
    changed = np.any(image != obs.rgb, axis=2)
    assert 0.01 < changed.mean() < 0.5  # outlines and labels drawn, the scene still visible
    if result.constraints and "place(" in result.constraints[0]:
        assert np.any(np.all(image == picture._ARROW[::-1], axis=2))  # the arrow to the landmark (RGB)
    assert np.any(np.all(image == picture._REFERENT[::-1], axis=2))  # the referent highlighted
    path = picture.save(result, obs, tmp_path / "scene.png")
    assert png_size(path) == (obs.camera.width, obs.camera.height)
    from lpmtool.errors import BadInput

    with pytest.raises(BadInput, match="PNG"):
        picture.save(result, obs, tmp_path / "scene.jpg")
