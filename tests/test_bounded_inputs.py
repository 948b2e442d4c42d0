"""Inputs bounded and checked (issue 30.5): --beam's upper limit, agree's unknown annotators, a UTF-8 BOM, errors
as JSON under --json, folders/FIFOs where a file belongs, one rule for --gif and --png, a truncated PNG and a
decompression bomb in an observation folder. Each is a one-line error and exit 2, before any work."""

from __future__ import annotations

import json
import os
import zlib
from pathlib import Path

import numpy as np
import pytest

from lpmtool.cli import main
from lpmtool.dcg.search import MAX_BEAM_WIDTH

FIXTURE_CORPUS = Path(__file__).parent / "fixtures" / "annotate_corpus"


def _one_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


@pytest.mark.parametrize("command", [["ground", "scene01", "pick up the green cup"], ["shell", "scene01"]])
def test_beam_has_a_documented_upper_limit(command, capsys):
    assert main([*command, "--beam", "100000"]) == 2
    assert f"--beam 100000: must be 1 to {MAX_BEAM_WIDTH}" in _one_error(capsys)
    assert main([*command, "--beam", "0"]) == 2
    assert main(["ground", "--help"]) == 0
    assert "1 to 64" in capsys.readouterr().out


def test_ground_json_errors_are_json(capsys):
    assert main(["ground", "scene01", "pick up the purple ball", "--json"]) == 2
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["exit_code"] == 2 and "unknown word 'purple'" in doc["error"]
    assert len(captured.err.strip().splitlines()) == 1


@pytest.fixture
def annotated(tmp_path):
    """A small corpus with two annotators' files (alice, bob)."""
    from annotate_support import make_corpus, scenes

    from lpmtool.annotate_core import open_session

    corpus = make_corpus(tmp_path)
    for name in ("alice", "bob"):
        session, _ = open_session(corpus, name, scene_objects=scenes(corpus).scene_objects)
        session.toggle("fx01-01", "perceptual", "/0/2", "cd:blue")
        session.mark_reviewed("fx01-02")
        session.log.release()
    return corpus


def test_agree_refuses_an_unknown_annotator(annotated, capsys):
    assert main(["agree", str(annotated), "--annotators", "alice,bob", "--json"]) == 0
    capsys.readouterr()
    assert main(["agree", str(annotated), "--annotators", "alice,nobody"]) == 2
    line = _one_error(capsys)
    assert "no annotator file for 'nobody'" in line and "(known: alice, bob)" in line


def test_an_annotator_file_with_a_bom_keeps_its_first_record(annotated):
    from lpmtool.corpus.store import scan_log

    path = annotated / "annotators" / "alice.jsonl"
    plain = scan_log(path)
    assert plain[0]
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    good, bad, _ = scan_log(path)
    assert bad == [] and [obj for _, obj in good] == [obj for _, obj in plain[0]]


def test_a_fifo_as_the_scene_is_refused_not_waited_on(tmp_path, capsys):
    fifo = tmp_path / "scene.json"
    os.mkfifo(fifo)
    assert main(["ground", str(fifo), "pick up the green cup"]) == 2
    assert "not a spec file (not a regular file)" in _one_error(capsys)


def test_a_folder_named_like_a_spec_is_an_observation_folder_and_its_missing_files_are_one_line(tmp_path, capsys):
    folder = tmp_path / "spec.json"  # a folder is an observation folder, whatever its name (the one loader)
    folder.mkdir()
    assert main(["execute", str(folder), "pick up the green cup"]) == 2
    error = _one_error(capsys)
    assert "camera.json: missing" in error and "rgb.png, depth.png and camera.json" in error


@pytest.mark.parametrize("option, name, message", [
    ("--png", "missing/a.png", "no such folder (create it first)"),
    ("--png", "a.jpg", "give a name ending in .png"),
    ("--png", "folder.png", "is a folder"),
    ("--gif", "missing/a.gif", "no such folder (create it first)"),
    ("--gif", "a.png", "give a name ending in .gif"),
    ("--gif", "folder.gif", "is a folder"),
])
def test_gif_and_png_follow_one_rule_before_any_work(tmp_path, capsys, option, name, message):
    (tmp_path / "folder.png").mkdir()
    (tmp_path / "folder.gif").mkdir()
    command = "ground" if option == "--png" else "execute"
    assert main([command, "nosuchscene", "pick up the green cup", option, str(tmp_path / name)]) == 2
    assert message in _one_error(capsys)  # (the scene is unknown too: the output file is checked first)
    assert not (tmp_path / "missing").exists()


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    return len(data).to_bytes(4, "big") + kind + data + zlib.crc32(kind + data).to_bytes(4, "big")


@pytest.fixture
def observation_folder(tmp_path):
    from lpmtool.observation import Camera, Observation
    from lpmtool.observation_io import save_observation

    k = np.array([[300.0, 0, 32], [0, 300.0, 24], [0, 0, 1]])
    obs = Observation("x", np.full((48, 64, 3), 90, np.uint8), np.full((48, 64), 1.0, np.float32),
                      Camera(64, 48, k, np.eye(4), 0.1, 10.0))
    return save_observation(obs, tmp_path / "frame")


def test_a_truncated_png_is_one_line_without_libpng(observation_folder, capfd):
    from lpmtool.errors import BadInput
    from lpmtool.observation_io import read_observation

    rgb = Path(observation_folder) / "rgb.png"
    rgb.write_bytes(rgb.read_bytes()[:-30])
    with pytest.raises(BadInput, match="rgb.png: a truncated PNG"):
        read_observation(observation_folder)
    rgb.write_bytes(rgb.read_bytes()[:60] + b"\0" * 40 + _png_chunk(b"IEND", b""))  # damaged inside
    with pytest.raises(BadInput, match="rgb.png: a damaged PNG that cannot be decoded"):
        read_observation(observation_folder)
    assert "libpng" not in capfd.readouterr().err


def test_a_decompression_bomb_in_an_observation_folder_is_refused(observation_folder):
    from lpmtool.errors import BadInput
    from lpmtool.observation_io import read_observation

    width = height = 50_000  # 2.5 gigapixels declared by a file of a few hundred bytes
    ihdr = width.to_bytes(4, "big") + height.to_bytes(4, "big") + bytes([8, 2, 0, 0, 0])
    bomb = b"\x89PNG\r\n\x1a\n" + _png_chunk(b"IHDR", ihdr) + _png_chunk(b"IDAT", zlib.compress(b"\0" * 1000)) \
        + _png_chunk(b"IEND", b"")
    (Path(observation_folder) / "rgb.png").write_bytes(bomb)
    with pytest.raises(BadInput, match="declares 50000×50000 pixels, more than the 40,000,000"):
        read_observation(observation_folder)


def test_a_file_where_the_cache_folder_belongs_is_one_line(tmp_path, monkeypatch, capsys):
    (tmp_path / "cache").write_text("x")
    monkeypatch.setenv("LPMTOOL_CACHE", str(tmp_path / "cache"))
    assert main(["scenes", "render", "scene01"]) == 2
    assert "is a file, not a folder" in _one_error(capsys)
