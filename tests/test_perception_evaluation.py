"""The evaluator: matching candidates to true objects by pixel overlap, segmentation figures, element scores."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from _perception_synth import demo_scene, render

from lpmtool.evaluation.matching import match_objects, score_segmentation
from lpmtool.evaluation.perception import PerceptionScores
from lpmtool.perception.segmentation import segment
from lpmtool.world_model import PerceivedObject, WorldModel

COLORS = ["red", "blue", "green", "yellow"]
GEOMS = ["sphere", "cylinder", "cuboid", "cuboid"]


@pytest.fixture(scope="module")
def scene():
    spec = demo_scene()
    obs, inst = render(spec)
    seg = segment(obs)
    objects = []
    for i, p in enumerate(spec.prims):
        size = p.size if p.kind == "box" else ((2 * p.size[0],) * 2 + ((p.size[1],) if p.kind == "cylinder"
                                                                       else (2 * p.size[0],)))
        pos = (p.center[0], p.center[1], size[2] / 2)
        lo = tuple(np.subtract(pos, np.divide(size, 2)))
        hi = tuple(np.add(pos, np.divide(size, 2)))
        objects.append(SimpleNamespace(
            id=f"o{i + 1}", kind="thing", label=None, color=COLORS[i], geometry=GEOMS[i], position=pos,
            orientation=(0.0, 0.0, np.sin(p.yaw / 2), np.cos(p.yaw / 2)), extent=size, aabb=(lo, hi),
            region="center", visible_pixels=int((inst == i).sum())))
    truth = SimpleNamespace(instance_mask=inst, objects=objects)
    return seg, truth


def world_model(groups) -> WorldModel:
    objs = [PerceivedObject(f"c{k + 1}", pixels=np.asarray(g)) for k, g in enumerate(groups)]
    return WorldModel("synthetic", objs, [], candidates=len(objs))


def test_candidates_match_the_object_owning_most_of_their_pixels(scene):
    seg, truth = scene
    wm = world_model([c.pixels for c in seg.candidates])
    matches = match_objects(wm, truth)
    assert len(matches) == 4 and sorted(matches.values()) == ["o1", "o2", "o3", "o4"]
    s = score_segmentation(wm, truth)
    assert (s.visible, s.found, s.merged, s.split, s.spurious, s.fragments) == (4, 4, 0, 0, 0, 0)


def test_merged_split_and_spurious_candidates_are_counted(scene):
    seg, truth = scene
    mask = truth.instance_mask.ravel()
    a, b, c, d = (np.flatnonzero(mask == i) for i in range(4))
    table = np.flatnonzero(mask == -1)[:500]
    half = len(c) // 2
    wm = world_model([np.concatenate([a, b]), c[:half], c[half:], d, table])
    s = score_segmentation(wm, truth)
    assert s.split == 1 and s.split_ids == ["o3"]
    assert s.merged == 1 and s.spurious == 1
    assert s.found == 3  # o1 or o2 is lost in the merge; the split o3 is still found
    assert s.fragments == 1  # the second half of o3


def test_a_small_piece_cut_off_an_object_is_a_fragment_not_a_split(scene):
    seg, truth = scene
    mask = truth.instance_mask.ravel()
    a, b, c, d = (np.flatnonzero(mask == i) for i in range(4))
    cap = len(c) // 20  # 5% of the object: below the split share, but a second object in the world model
    s = score_segmentation(world_model([a, b, c[cap:], c[:cap], d]), truth)
    assert (s.found, s.split, s.merged, s.spurious) == (4, 0, 0, 0)
    assert s.fragments == 1


def test_element_scores_on_a_perfect_world_model(scene):
    seg, truth = scene
    matches = {}
    objs = []
    for k, cand in enumerate(seg.candidates):
        objs.append(PerceivedObject(f"c{k + 1}", pixels=cand.pixels))
    wm = WorldModel("synthetic", objs, [], candidates=len(objs))
    matches = match_objects(wm, truth)
    for o in wm.objects:
        t = next(t for t in truth.objects if t.id == matches[o.id])
        o.properties.update(color=t.color, geometry=t.geometry, region="center", label="other")
    scores = PerceptionScores()
    scores.add_scene(wm, truth)
    table = scores.table()
    assert table["families"]["cd"]["accuracy"] == 1.0
    assert table["families"]["gd"]["accuracy"] == 1.0
    assert table["symbols"]["cd:red"] == {"precision": 1.0, "recall": 1.0, "support": 1, "predicted": 1}
    assert table["symbols"]["cd:white"]["precision"] is None


@pytest.mark.slow
def test_corpus_scenes_meet_the_segmentation_colour_and_geometry_targets():
    from lpmtool.evaluation.perception import evaluate
    from lpmtool.perception import Pipeline
    from lpmtool.symbols import independent_symbols

    no_labels = [s for s in independent_symbols() if s.element.family != "ld"]
    out = evaluate(["scene01", "scene04", "scene08"], Pipeline(label_model=None), configuration=no_labels)
    seg = out["segmentation"]["rates"]
    assert seg["found"] >= 0.95 and seg["merged"] <= 0.05 and seg["split"] <= 0.05
    assert out["families"]["cd"]["accuracy"] >= 0.95
    assert out["families"]["gd"]["accuracy"] >= 0.90
    assert out["families"]["rd"]["accuracy"] >= 0.90


def test_a_missing_label_model_is_trained_on_first_use_by_the_training_module(tmp_path, monkeypatch, capsys):
    import lpmtool.evaluation.label_training as training
    from lpmtool.perception import label
    from lpmtool.perception.pipeline import Pipeline

    calls = []

    def fake_train(path):
        calls.append(path)
        return "model", {}

    monkeypatch.setattr(training, "train_label_model", fake_train)
    assert training.load_or_train(tmp_path / "label_mlp.npz") == "model"
    assert calls == [tmp_path / "label_mlp.npz"]
    assert "training it now" in capsys.readouterr().err
    # perception itself only loads: a missing file is bad input that says how to train it
    with pytest.raises(label.MissingLabelModel, match="lpmtool perception train"):
        label.load_label_model(tmp_path / "label_mlp.npz")
    monkeypatch.setenv("LPMTOOL_MODELS", str(tmp_path / "empty"))
    with pytest.raises(label.MissingLabelModel):
        _ = Pipeline().label_model
    assert calls == [tmp_path / "label_mlp.npz"]


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
def test_label_training_from_generated_scenes_is_deterministic(tmp_path):
    from lpmtool.evaluation.label_training import train_label_model
    from lpmtool.perception.label import LabelClassifier

    tiny = {"hidden_layer_sizes": (16,), "max_iter": 20}
    a, info = train_label_model(tmp_path / "a.npz", seed=1, n_scenes=1, progress=False, classifier_params=tiny,
                                clutter=0)
    b, _ = train_label_model(tmp_path / "b.npz", seed=1, n_scenes=1, progress=False, classifier_params=tiny,
                             clutter=0)
    assert info["crops"] >= 5 and info["seed_base"] >= 100_000
    # noise augmentation: the scene's crops as rendered and through the Kinect-like depth-noise model
    per = info["crops_per_condition"]
    assert set(per) == {"none", "kinect"} and sum(per.values()) == info["crops"] and per["kinect"] > 0
    rng = np.random.default_rng(0)
    x = rng.integers(0, 255, size=(5, 32, 32, 3), dtype=np.uint8)
    sizes = np.full((5, 3), 0.5, dtype=np.float32)
    heights = rng.random((5, 16, 16)).astype(np.float32)  # the candidates' height maps (label.HEIGHT_SIZE)
    assert np.array_equal(a.predict_proba(x, sizes, heights), b.predict_proba(x, sizes, heights))
    # the network takes the size features and the height map; occluded copies augment the crops
    assert a.uses_height and a.uses_shape and info["occluded_crops"] > 0
    loaded = LabelClassifier.load(tmp_path / "a.npz")
    assert np.array_equal(loaded.predict_proba(x, sizes, heights), a.predict_proba(x, sizes, heights))
    assert loaded.metadata["training"]["scenes"] == 1
