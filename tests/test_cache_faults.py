"""Caches that verify themselves (issue 30.1): each cache kind -- renders, textures, the generated corpora, the
shipped models copied on first use -- under five faults: zero bytes, truncated, random bytes, the wrong shape
(a well-formed file of the wrong content), a folder in its place. A bad entry is rebuilt once with a one-line
note and the rebuilt one equals the original; a folder is a one-line error naming it (exit 2 via the CLI).
Also: PyBullet's native warnings never reach stdout; a malformed fingerprint is bad input; an empty render is
never reported as an interrupt."""

from __future__ import annotations

import hashlib
import io
import json
import os
import shutil

import numpy as np
import pytest

from lpmtool import model_files, shipped
from lpmtool.cli import main
from lpmtool.errors import BadInput

FAULTS = ("zero", "truncated", "random", "shape", "folder")


def _inject(path, fault, wrong_shape: bytes) -> None:
    data = path.read_bytes()
    if fault == "folder":
        path.unlink()
        path.mkdir()
        (path / "x").write_text("x")
        return
    path.write_bytes({"zero": b"", "truncated": data[: len(data) // 2],
                      "random": np.random.default_rng(0).bytes(len(data)), "shape": wrong_shape}[fault])


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LPMTOOL_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """A small scene rendered once (into a cache of its own)."""
    from lpmtool.world import generate_spec, get_observation
    from lpmtool.world.cache import render_path

    spec = generate_spec(5, seed=5, scene_id="faults01", check_visibility=False)
    mp = pytest.MonkeyPatch()
    mp.setenv("LPMTOOL_CACHE", str(tmp_path_factory.mktemp("render") / "cache"))
    try:
        observation = get_observation(spec)
        return spec, observation, render_path(spec).read_bytes()
    finally:
        mp.undo()


@pytest.fixture
def small_spec(rendered, cache):
    """The small scene, its render already in this test's cache."""
    from lpmtool.world.cache import render_path

    spec, _, data = rendered
    path = render_path(spec)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return spec


def _npz(**arrays) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


@pytest.mark.parametrize("fault", FAULTS)
def test_a_damaged_render_is_rendered_again_once(rendered, small_spec, fault, capsys):
    from lpmtool.world import get_ground_truth, get_observation
    from lpmtool.world.cache import check_render, render_path

    first = rendered[1]
    path = render_path(small_spec)
    assert check_render(small_spec)
    capsys.readouterr()
    _inject(path, fault, _npz(rgb=np.zeros((4, 4), np.uint8), depth=np.zeros((4, 4), np.float32)))
    assert not check_render(small_spec)
    if fault == "folder":
        with pytest.raises(BadInput, match="a folder where a cached render belongs"):
            get_observation(small_spec)
        return
    again = get_observation(small_spec)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a damaged cached render" in err[0] and "rendering faults01 again" in err[0]
    assert np.array_equal(again.rgb, first.rgb) and check_render(small_spec)
    get_ground_truth(small_spec)
    assert capsys.readouterr().err == ""  # rebuilt once: the next read is clean


def test_a_render_of_other_inputs_copied_over_the_file_is_caught(small_spec, capsys):
    import dataclasses

    from lpmtool.world import get_observation
    from lpmtool.world.cache import render_key, render_path, save

    obs = get_observation(small_spec)
    other = dataclasses.replace(small_spec, table_size=(small_spec.table_size[0] + 0.1, small_spec.table_size[1]))
    from lpmtool.world.ground_truth import GroundTruth

    save(render_path(small_spec), obs, GroundTruth(small_spec.id, np.zeros(obs.depth.shape, np.int32), []),
         render_key(other))
    capsys.readouterr()
    get_observation(small_spec)
    assert "holds the render keyed" in capsys.readouterr().err


def test_an_empty_render_is_not_cached_nor_an_interrupt(small_spec, tmp_path, capsys):
    from lpmtool.world import write_spec
    from lpmtool.world.cache import render_path

    spec_path = write_spec(small_spec, tmp_path / "specs")
    render_path(small_spec).write_bytes(b"")
    code = main(["scenes", "render", str(spec_path), "--json"])
    captured = capsys.readouterr()
    assert code == 0 and json.loads(captured.out)["renders"][0]["cached"] is False  # an empty file is not cached
    assert "interrupted" not in captured.err


@pytest.mark.parametrize("fault", FAULTS)
def test_a_damaged_texture_is_painted_again_once(cache, fault, capsys):
    from lpmtool.world.catalogue import catalogue
    from lpmtool.world.textures import texture_file

    kind = next(iter(catalogue().kinds.values()))
    path = texture_file(kind, "red")
    original = path.read_bytes()
    other = texture_file(kind, "blue").read_bytes()  # a well-formed PNG of another texture
    capsys.readouterr()
    _inject(path, fault, other)
    if fault == "folder":
        with pytest.raises(BadInput, match="a folder where a cached texture belongs"):
            texture_file(kind, "red")
        return
    assert texture_file(kind, "red") == path
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a damaged cached texture" in err[0]
    assert path.read_bytes() == original
    texture_file(kind, "red")
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("fault", FAULTS)
def test_a_damaged_copy_of_a_shipped_model_is_copied_again_once(tmp_path, monkeypatch, fault):
    monkeypatch.delenv("LPMTOOL_MODELS", raising=False)
    monkeypatch.setenv("LPMTOOL_ROOT", str(tmp_path))
    said = []
    folder = shipped.models_folder(None, log=said.append)
    assert folder == tmp_path / "models" and len(said) == 1 and "first use" in said[0]
    path = folder / "lpm.npz"
    _inject(path, fault, (folder / "sg.npz").read_bytes())  # a model file of the wrong kind
    if fault == "folder":
        with pytest.raises(BadInput, match="lpm.npz is a folder, not a model file"):
            shipped.models_folder(None, log=said.append)
        return
    shipped.models_folder(None, log=said.append)
    assert len(said) == 2 and "copying the shipped lpm.npz again" in said[1] and "\n" not in said[1]
    assert path.read_bytes() == (shipped.SHIPPED_DIR / "lpm.npz").read_bytes()
    shipped.models_folder(None, log=said.append)
    assert len(said) == 2


def test_a_model_trained_into_the_copied_folder_is_kept(tmp_path, monkeypatch):
    monkeypatch.delenv("LPMTOOL_MODELS", raising=False)
    monkeypatch.setenv("LPMTOOL_ROOT", str(tmp_path))
    folder = shipped.models_folder(None, log=lambda m: None)
    model_files.save(folder / "label_mlp.npz", "label", {"retrained": True})  # e.g. `lpmtool perception train`
    shipped.models_folder(None, log=lambda m: None)
    assert model_files.load(folder / "label_mlp.npz", "label")[0] == {"retrained": True}


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """One generated benchmark scene, built in the checkout's own cache (shared with the other tests, so built
    once), its index, spec and render copied into a cache of this module's."""
    from lpmtool import paths
    from lpmtool.corpus.generated import corpus_root, generated_corpus
    from lpmtool.world import load_spec
    from lpmtool.world.cache import render_path

    corpus = generated_corpus("bench", n_scenes=1, per_scene=3)
    shared, cache = paths.cache_dir(), tmp_path_factory.mktemp("gen") / "cache"
    spec = corpus.instructions[0].spec
    files = [spec, render_path(load_spec(spec))]
    files += [p for p in (corpus_root("bench") / "k3").glob("*.jsonl")
              if int(p.stem.removeprefix("bench")) <= int(spec.stem.removeprefix("bench"))]
    for f in files:
        target = cache / f.relative_to(shared)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(f, target)
    return cache, corpus, (cache / "generated" / corpus_root("bench").name / "k3" / f"{spec.stem}.jsonl")


@pytest.mark.parametrize("fault", FAULTS)
def test_a_damaged_generated_scene_is_built_again_once(generated, tmp_path, monkeypatch, capsys, fault):
    from lpmtool.corpus.generated import generated_corpus

    source, corpus, source_index = generated
    cache = tmp_path / "cache"
    shutil.copytree(source, cache)
    monkeypatch.setenv("LPMTOOL_CACHE", str(cache))
    index = cache / source_index.relative_to(source)
    lines = index.read_text().splitlines()
    _inject(index, fault, ("\n".join([lines[0], json.dumps({"id": "x"})]) + "\n").encode())
    if fault == "truncated":  # cut at a line: a file that parses, one record short of its header
        index.write_text("\n".join(lines[:-1]) + "\n")
    if fault == "folder":
        with pytest.raises(BadInput, match="a folder where a cached generated scene belongs"):
            generated_corpus("bench", n_scenes=1, per_scene=3)
        return
    from lpmtool.corpus import generated as module

    attempt = int(index.stem.removeprefix("bench"))
    with pytest.raises(module._DamagedIndex):  # every fault is caught by the check on read
        module._read_index(index, index.parent.parent, "bench", attempt, 3)
    if fault != "truncated":  # (building a scene again renders it: once is enough for the suite)
        return
    again = generated_corpus("bench", n_scenes=1, per_scene=3)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a damaged cached generated scene" in err[0] and "building it again" in err[0]
    assert [i.to_json() for i in again.instructions] == [i.to_json() for i in corpus.instructions]
    generated_corpus("bench", n_scenes=1, per_scene=3)
    assert capsys.readouterr().err == ""


def test_pybullet_warnings_never_reach_stdout(tmp_path, capfd):
    from lpmtool.world.render import _pybullet

    bad = tmp_path / "bad.png"
    bad.write_bytes(b"garbage")
    pb = _pybullet()
    client = pb.connect(pb.DIRECT)
    try:
        pb.loadTexture(str(bad), physicsClientId=client)
    finally:
        pb.disconnect(physicsClientId=client)
    out, err = capfd.readouterr()
    assert out == "" and "b3Warning" in err


@pytest.mark.parametrize("text", ["[1,2]", "null", '"str"', '{"constants":"x"}', "{not json", ""])
def test_a_malformed_fingerprint_is_bad_input(tmp_path, monkeypatch, capsys, text):
    folder = tmp_path / "models"
    folder.mkdir()
    for name in shipped.MODEL_FILES:
        os.symlink(shipped.SHIPPED_DIR / name, folder / name)
    (folder / shipped.FINGERPRINT_FILE).write_text(text)
    code = main(["ground", "scene01", "pick up the green cup", "--models", str(folder)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "fingerprint.json" in err[0]


@pytest.mark.parametrize("setup, message", [
    ("missing", "no such folder; `lpmtool train --models"),
    ("empty", "is empty: run `lpmtool train --models"),
    ("no_sg", "has no sg.npz: run `lpmtool train --models"),
    ("file", "is a file, not a folder of trained models"),
    ("joblib", "(label_mlp.joblib, lpm.joblib, sg.joblib are the old pickle format, never read)"),
])
def test_a_wrong_models_folder_is_one_line_and_never_trains(tmp_path, monkeypatch, capsys, setup, message):
    import lpmtool.training

    monkeypatch.setattr(lpmtool.training, "train_models", lambda *a, **k: pytest.fail("trained"))
    folder = tmp_path / "models"
    if setup == "file":
        folder.write_text("x")
    elif setup != "missing":
        folder.mkdir()
    if setup == "no_sg":
        for name in ("lpm.npz", "label_mlp.npz"):
            shutil.copyfile(shipped.SHIPPED_DIR / name, folder / name)
    if setup == "joblib":
        for name in ("lpm.joblib", "sg.joblib", "label_mlp.joblib"):
            (folder / name).write_bytes(b"\x80\x04old")
    code = main(["ground", "scene01", "pick up the green cup", "--models", str(folder)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0], err


def test_the_sidecar_hash_is_what_was_written(cache):
    from lpmtool.world.catalogue import catalogue
    from lpmtool.world.textures import texture_file

    kind = next(iter(catalogue().kinds.values()))
    path = texture_file(kind, "green")
    recorded = path.with_name(path.name + ".sha256").read_text().strip()
    assert recorded == hashlib.sha256(path.read_bytes()).hexdigest()


def test_a_copy_of_older_shipped_models_is_refreshed_once_keeping_a_retrained_file(tmp_path, monkeypatch):
    ship = tmp_path / "shipped"
    ship.mkdir()
    for name in (*shipped.MODEL_FILES, shipped.FINGERPRINT_FILE):
        shutil.copyfile(shipped.SHIPPED_DIR / name, ship / name)
    monkeypatch.setattr(shipped, "SHIPPED_DIR", ship)
    monkeypatch.delenv("LPMTOOL_MODELS", raising=False)
    monkeypatch.setenv("LPMTOOL_ROOT", str(tmp_path))
    said = []
    folder = shipped.models_folder(None, log=said.append)
    model_files.save(folder / "label_mlp.npz", "label", {"retrained": "here"})  # `perception train` in place
    for name in ("lpm.npz", "label_mlp.npz"):  # a newer checkout ships other models
        model_files.save(ship / name, shipped.KINDS[name], {"newer": name})
    shipped.write_fingerprint(ship)
    shipped.models_folder(None, log=said.append)
    assert len(said) == 2 and "the shipped models changed" in said[1] and "copying lpm.npz again" in said[1]
    assert model_files.load(folder / "lpm.npz", "lpm")[0] == {"newer": "lpm.npz"}
    assert model_files.load(folder / "label_mlp.npz", "label")[0] == {"retrained": "here"}
    shipped.models_folder(None, log=said.append)
    assert len(said) == 2
