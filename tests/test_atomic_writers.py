"""The writers outside the model files go through `lpmtool.atomic`: a failed write leaves the old file whole
and no temporary file behind (scene specs, the execute GIF)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from lpmtool.world import generate_spec, load_spec, write_spec


def _fail_rename(monkeypatch):
    def refuse(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("os.replace", refuse)


def test_a_failed_spec_write_keeps_the_old_spec(tmp_path, monkeypatch):
    old = generate_spec(5, seed=1, check_visibility=False)
    path = write_spec(old, tmp_path)
    assert path == tmp_path / f"{old.id}.json" and load_spec(path) == old
    new = replace(old, objects=generate_spec(6, seed=2, check_visibility=False).objects)  # the same id, other objects
    _fail_rename(monkeypatch)
    with pytest.raises(OSError, match="No space"):
        write_spec(new, tmp_path)
    assert load_spec(path) == old
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]  # no temporary file left


def test_the_gif_is_written_atomically(tmp_path, monkeypatch):
    from PIL import Image

    from lpmtool.execute.run import write_gif

    frames = [np.full((24, 32, 3), v, dtype=np.uint8) for v in (0, 120, 240)]
    path = write_gif(frames, tmp_path / "run.gif")
    with Image.open(path) as gif:
        assert gif.format == "GIF" and gif.n_frames == 3
    before = path.read_bytes()
    _fail_rename(monkeypatch)
    with pytest.raises(OSError):
        write_gif(frames[:1], path)
    assert path.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["run.gif"]
