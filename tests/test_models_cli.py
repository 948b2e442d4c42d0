"""`lpmtool ground` and `lpmtool train` bad input: no rendering, no training."""

from __future__ import annotations

from lpmtool.cli import main


def test_ground_with_a_corrupt_model_file_says_how_to_fix_it(tmp_path, monkeypatch, capsys):
    for name in ("lpm.npz", "sg.npz", "label_mlp.npz"):
        (tmp_path / name).write_bytes(b"garbage")
    monkeypatch.setenv("LPMTOOL_MODELS", str(tmp_path))
    code = main(["ground", "scene01", "pick up the soccer ball"])
    err = capsys.readouterr().err
    assert code == 2
    assert "label_mlp.npz: not an lpmtool model file" in err and "lpmtool perception train" in err
    assert len(err.strip().splitlines()) == 1


def test_ground_rejects_unknown_words_and_scenes(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("LPMTOOL_MODELS", str(tmp_path))
    assert main(["ground", "scene01", "pick up the purple ball"]) == 2
    assert "unknown word 'purple'" in capsys.readouterr().err
    assert main(["ground", "nosuchscene", "pick up the ball"]) == 2
    assert main(["train", "--sg-world", "imagined"]) == 2
