"""Model files that cannot run code (`lpmtool.model_files`): npz arrays + JSON, read with allow_pickle=False.

A crafted pickle, an npz holding a pickled object array, a header naming an untrusted class and a decompression
bomb are each refused with a one-line error (exit 2 through the CLI), and nothing in them runs (the marker file
their payload would write never appears). The shipped models predict bit for bit what they predicted when they
were shipped (`tests/fixtures/shipped_model_outputs.json`, written by `benchmarks/shipped_outputs.py`; at the
conversion from joblib it held the joblib files' outputs, which the npz files matched)."""

from __future__ import annotations

import io
import json
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest

from lpmtool import model_files, shipped
from lpmtool.cli import main
from lpmtool.errors import BadInput

FIXTURE = Path(__file__).parent / "fixtures" / "shipped_model_outputs.json"


class _WritesMarker:
    """Unpickling this calls ``open(marker, 'w')``: what a malicious model file would do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


def _models_folder(tmp_path: Path, name: str, data: bytes) -> Path:
    folder = tmp_path / "models"
    folder.mkdir(exist_ok=True)
    for other in shipped.MODEL_FILES:
        (folder / other).write_bytes((shipped.SHIPPED_DIR / other).read_bytes())
    (folder / name).write_bytes(data)
    return folder


@pytest.mark.parametrize("name", ["lpm.npz", "sg.npz", "label_mlp.npz"])
def test_a_crafted_pickle_is_refused_and_never_runs(tmp_path, monkeypatch, capsys, name):
    marker = tmp_path / "marker"
    blob = pickle.dumps({"format": "lpmtool-dcg", "version": 1, "kind": "lpm", "payload": _WritesMarker(marker)})
    folder = _models_folder(tmp_path, name, blob)
    monkeypatch.setenv("LPMTOOL_MODELS", str(folder))
    code = main(["ground", "scene01", "pick up the green cup", "--complete"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert f"{name}: a pickle" in err and "never loaded because it can run code" in err
    assert not marker.exists()


def test_an_npz_with_a_pickled_object_array_is_refused_and_never_runs(tmp_path):
    marker = tmp_path / "marker"
    header = json.dumps({"format": model_files.FORMAT, "version": model_files.VERSION, "kind": "lpm",
                         "features": 8, "state": {"$array": "a0", "$id": 0}}).encode()
    buffer = io.BytesIO()
    np.savez(buffer, __model__=np.frombuffer(header, np.uint8),
             a0=np.array([_WritesMarker(marker)], dtype=object))
    path = tmp_path / "lpm.npz"
    path.write_bytes(buffer.getvalue())
    with pytest.raises(BadInput, match="lpm.npz: a damaged model file .*allow_pickle"):
        model_files.load(path, "lpm")
    assert not marker.exists()


def _crafted(path: Path, state: object, kind: str = "lpm") -> Path:
    header = json.dumps({"format": model_files.FORMAT, "version": model_files.VERSION, "kind": kind,
                         "features": 8, "state": state}).encode()
    buffer = io.BytesIO()
    np.savez(buffer, __model__=np.frombuffer(header, np.uint8))
    path.write_bytes(buffer.getvalue())
    return path


@pytest.mark.parametrize("state, message", [
    ({"$object": "os.system", "state": {}}, "names the class 'os.system', which is not a trusted model class"),
    ({"$object": "dcg.DCG"}, "DCG without its state"),
    ({"$array": "a9"}, "array 'a9' is missing"),
    ({"$ref": 3}, "reference 3 before its object"),
    ({"$set": [[1, 2]]}, "an unhashable set member"),
    ({"x": 1}, "an unknown tag 'x'"),
])
def test_a_crafted_header_is_refused_in_one_line(tmp_path, state, message):
    with pytest.raises(BadInput, match=message) as info:
        model_files.load(_crafted(tmp_path / "m.npz", state), "lpm")
    assert "\n" not in str(info.value)


def test_a_decompression_bomb_is_refused_before_it_is_unpacked(tmp_path, monkeypatch):
    path = model_files.save(tmp_path / "bomb.npz", "lpm", {"zeros": np.zeros(300_000)})  # 2.4 MB unpacked
    assert path.stat().st_size < 20_000
    monkeypatch.setattr(model_files, "MAX_UNPACKED_BYTES", 1_000_000)
    with pytest.raises(BadInput, match="bomb.npz: unpacks to 2 MB .*refused"):
        model_files.load(path, "lpm")


@pytest.mark.parametrize("data, message", [
    (b"", "an empty file"), (b"PK\x03\x04" + b"\0" * 40, "a damaged model file"),
    (bytes(range(256)) * 4, "not an lpmtool model file"), (b"\x80\x04garbage", "a pickle"),
])
def test_damaged_files_are_named(tmp_path, data, message):
    path = tmp_path / "lpm.npz"
    path.write_bytes(data)
    with pytest.raises(BadInput, match=f"lpm.npz: {message}"):
        model_files.load(path, "lpm")


def test_plain_data_round_trips_with_its_types_and_shared_references(tmp_path):
    shared = np.arange(3, dtype=np.uint64)
    value = {"t": (1, "a", None), "s": {3, 1}, "f": frozenset({"x"}), 2: [1.5, float("nan"), -0.0, float("inf")],
             ("k", 1): np.float64(0.1), "shared": [shared, shared], "big": 2**63 + 5, "b": True}
    back, header = model_files.load(model_files.save(tmp_path / "v.npz", "lpm", value, features=3), "lpm")
    assert header["features"] == 3 and list(back) == list(value)
    assert back["t"] == (1, "a", None) and back["s"] == {1, 3} and back["f"] == frozenset({"x"})
    assert back[2][0] == 1.5 and np.isnan(back[2][1]) and str(back[2][2]) == "-0.0" and back[2][3] == np.inf
    assert type(back[("k", 1)]) is np.float64 and back["big"] == 2**63 + 5 and back["b"] is True
    assert back["shared"][0] is back["shared"][1] and back["shared"][0].dtype == np.uint64


def test_an_untrusted_class_is_not_saved(tmp_path):
    with pytest.raises(TypeError, match="not a trusted model class"):
        model_files.save(tmp_path / "x.npz", "lpm", _WritesMarker(tmp_path / "m"))
    assert not (tmp_path / "x.npz").exists()


def test_every_trusted_class_resolves():
    for tag, where in model_files.TRUSTED.items():
        cls = model_files._resolve(tag)
        assert f"{cls.__module__}:{cls.__qualname__}" == where


def test_saving_uses_unique_temporary_names_and_leaves_none(tmp_path):
    model_files.save(tmp_path / "a.npz", "lpm", {"x": 1})
    model_files.save(tmp_path / "a.npz", "lpm", {"x": 2})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npz"]
    assert model_files.load(tmp_path / "a.npz", "lpm")[0] == {"x": 2}
    assert zipfile.is_zipfile(tmp_path / "a.npz")


def test_the_sg_saves_and_checks_its_feature_version(tmp_path):
    from lpmtool.models.sg import SymbolGroundingModel

    sg = SymbolGroundingModel.load(shipped.SHIPPED_DIR / "sg.npz")
    assert sg.features_version_ == SymbolGroundingModel.FEATURES
    sg.features_version_ = 7
    sg.save(tmp_path / "sg.npz")
    with pytest.raises(BadInput, match=r"sg.npz: symbol grounding model trained with features version 7 "
                                       r"\(this lpmtool reads 8\); run `lpmtool train`"):
        SymbolGroundingModel.load(tmp_path / "sg.npz")


def test_the_shipped_models_predict_what_they_predicted_when_shipped():
    """LPM on every corpus instruction, and the label network and the SG on the complete world models of the
    chain's test scenes: identical node groundings and label scores to the fixture `benchmarks/shipped_outputs.py`
    wrote when they were shipped (at the npz conversion, the joblib files' outputs; since, each `train --ship`)."""
    from chain_support import SCENES

    from lpmtool.corpus import load_corpus
    from lpmtool.models.lpm import LanguagePerceptionModel
    from lpmtool.models.sg import SymbolGroundingModel
    from lpmtool.perception import Pipeline
    from lpmtool.perception.label import LabelClassifier
    from lpmtool.world import get_observation

    expected = json.loads(FIXTURE.read_text())
    lpm = LanguagePerceptionModel.load(shipped.SHIPPED_DIR / "lpm.npz")
    sg = SymbolGroundingModel.load(shipped.SHIPPED_DIR / "sg.npz")
    pipeline = Pipeline(label_model=LabelClassifier.load(shipped.SHIPPED_DIR / "label_mlp.npz"))
    corpus = load_corpus()
    assert len(expected["lpm"]) == len(corpus.instructions) == 100
    for ins in corpus.instructions:
        assert lpm.infer(ins.phrases).nodes == expected["lpm"][ins.id], ins.id
    for scene in SCENES:
        wm = pipeline.perceive(get_observation(scene), "complete")
        assert [{"id": o.id, "label": o.properties.get("label"), "label_scores": o.properties.get("label_scores")}
                for o in wm.objects] == expected["world_models"][scene]
        for ins in corpus.instructions:
            if ins.scene == scene:
                assert sg.ground(ins.phrases, wm).nodes == expected["sg"][ins.id], ins.id
