"""Depth-noise models (seeded, as specified) and the depth conditioning that perception runs against them."""

from __future__ import annotations

import numpy as np
import pytest

from lpmtool import world
from lpmtool.errors import BadInput
from lpmtool.observation import Observation
from lpmtool.perception.depth_conditioning import _flying_pixels
from lpmtool.perception.segmentation import SEGMENTATION_PARAMS, condition_depth, segment
from lpmtool.world.noise import NOISE_MODELS, apply_noise


@pytest.fixture(scope="module")
def scene01():
    return world.get_observation("scene01")


@pytest.fixture(scope="module")
def truth01():
    return world.get_ground_truth("scene01")


def test_same_seed_same_depth_other_seed_other_depth(scene01):
    a, b = apply_noise(scene01, "kinect", 7), apply_noise(scene01, "kinect", 7)
    assert np.array_equal(a.depth, b.depth, equal_nan=True)
    c = apply_noise(scene01, "kinect", 8)
    assert not np.array_equal(a.depth, c.depth, equal_nan=True)
    assert np.array_equal(a.rgb, scene01.rgb) and a.camera is scene01.camera


def test_none_is_the_render_and_unknown_models_are_bad_input(scene01):
    assert apply_noise(scene01, "none", 0) is scene01
    with pytest.raises(BadInput, match="did you mean 'realsense'"):
        apply_noise(scene01, "realsens", 0)


@pytest.mark.parametrize("model", ["kinect", "realsense"])
def test_axial_noise_follows_the_model_and_depth_is_millimetres(scene01, truth01, model):
    noisy = apply_noise(scene01, model, 0).depth
    valid = np.isfinite(noisy)
    assert np.allclose(noisy[valid] * 1000, np.rint(noisy[valid] * 1000), atol=1e-3)  # 1 mm quantization
    assert 0.01 < (~valid).mean() < 0.15  # missing pixels, but not most of them
    # flat table pixels far from any object: the error spread matches sigma_z at their depth
    import cv2

    from lpmtool.perception.cloud import points_at

    height = points_at(scene01, np.arange(scene01.depth.size))[:, 2].reshape(scene01.depth.shape)
    on_table = (truth01.instance_mask < 0) & (np.abs(height) < 0.001)
    table = (cv2.erode(on_table.astype(np.uint8), np.ones((15, 15), np.uint8)) > 0) & valid
    table &= np.abs(scene01.depth - 1.0) < 0.05
    err = (noisy - scene01.depth)[table]
    expected = np.hypot(float(NOISE_MODELS[model].sigma_z(np.array(1.0))), 0.001 / np.sqrt(12))
    assert table.sum() > 5000 and 0.85 * expected < err.std() < 1.15 * expected


def test_missing_pixels_gather_at_edges_and_shadows_fall_left(scene01, truth01):
    noisy = apply_noise(scene01, "kinect", 0).depth
    mask = truth01.instance_mask
    obj = mask >= 0
    edge = np.zeros_like(obj)
    edge[:, 1:] |= obj[:, 1:] != obj[:, :-1]
    edge[:, :-1] |= obj[:, 1:] != obj[:, :-1]
    lost = ~np.isfinite(noisy)
    assert lost[edge].mean() > 5 * lost[~edge].mean()
    # background pixels just left of an object lose their return more often than those just right of it
    left_of = ~obj[:, :-1] & obj[:, 1:]
    right_of = obj[:, :-1] & ~obj[:, 1:]
    assert lost[:, :-1][left_of].mean() > 2 * lost[:, 1:][right_of].mean()


def test_flying_pixels_are_removed_and_small_holes_filled():
    depth = np.full((20, 20), 1.0, np.float32)
    depth[:, 10:] = 1.1  # a 10 cm step between two surfaces
    depth[5, 10] = 1.05  # a mixed return on the step
    depth[12, 3:5] = np.nan  # a 2-pixel hole in the near surface
    assert _flying_pixels(depth, SEGMENTATION_PARAMS["flying_jump"])[5, 10]
    k = np.array([[500.0, 0, 10], [0, 500.0, 10], [0, 0, 1]])
    from lpmtool.observation import Camera

    cam = Camera(20, 20, k, np.eye(4))
    out, timings = condition_depth(Observation("t", np.zeros((20, 20, 3), np.uint8), depth, cam), noise=0.0)
    assert out[5, 10] == pytest.approx(1.1) and np.isfinite(out[12, 3:5]).all()
    assert set(timings) == {"flying_filter_s", "hole_filling_s"}  # exact depth: no smoothing


def test_smoothing_runs_only_on_a_noisy_frame(scene01):
    assert "smoothing_s" not in segment(scene01).filter_timings
    seg = segment(apply_noise(scene01, "kinect", 0))
    assert "smoothing_s" in seg.filter_timings and seg.table.noise > SEGMENTATION_PARAMS["smooth_above"]


def test_noisy_segmentation_finds_the_objects(scene01, truth01):
    from lpmtool.evaluation.matching import score_segmentation
    from lpmtool.perception import Pipeline

    wm = Pipeline().perceive(apply_noise(scene01, "kinect", 0), ["cd:red", "cd:green", "cd:blue", "cd:white",
                                                                  "cd:yellow", "cd:orange"])
    score = score_segmentation(wm, truth01, scene="scene01").to_dict()
    assert score["found"] == score["visible"] and score["merged"] == 0 and score["spurious"] == 0


def test_noisy_cubes_stay_cuboids_and_exact_renders_keep_their_fits():
    """Noise puts a few points outside a cube's faces; the sides' densest bands still find the faces (before
    the robust estimates, scene02's orange cubes o9 and o14 were cylinders under this noise)."""
    from lpmtool.evaluation.matching import match_objects
    from lpmtool.perception.geometry import GeometryDetector
    from lpmtool.world_model import PerceivedObject, WorldModel

    clean, truth = world.get_observation("scene02"), world.get_ground_truth("scene02")
    kinds = {t.id: t.kind for t in truth.objects}
    det = GeometryDetector()
    for obs in (clean, apply_noise(clean, "kinect", 0)):
        seg = segment(obs)
        wm = WorldModel("scene02", [PerceivedObject(id=c.id, pixels=c.pixels, points=c.points)
                                    for c in seg.candidates], [], candidates=len(seg.candidates))
        match = match_objects(wm, truth)
        cubes = [c for c in seg.candidates if kinds.get(match.get(c.id)) == "cube"]
        assert len(cubes) == 4
        got = det([c.local for c in cubes], noise=seg.table.noise)
        assert [g["geometry"] for g in got] == ["cuboid"] * 4
        if obs is clean:  # an exact render has no table noise: the robust estimates do not run
            assert np.array_equal(det.supports([c.local for c in cubes], noise=seg.table.noise),
                                  det.supports([c.local for c in cubes]))


@pytest.mark.slow
@pytest.mark.parametrize("instruction", ["scene01-02", "scene01-06"])
def test_a_noisy_scene_still_grounds_a_corpus_instruction(instruction):
    import json

    from chain_support import small_grounder

    from lpmtool.evaluation.matching import TrueIds
    from lpmtool.paths import corpus_dir
    from lpmtool.symbols import parse_task_symbol

    text = next(json.loads(line)["text"] for line in (corpus_dir() / "instructions.jsonl").open()
                if json.loads(line)["id"] == instruction)
    gold = next(json.loads(line) for line in (corpus_dir() / "gold.jsonl").open()
                if json.loads(line)["instruction"] == instruction and json.loads(line)["space"] == "task")
    expected = sorted(s for s in gold["nodes"]["/"] if s.startswith("constraint:"))
    # a CI-sized chain (`Grounder()` would train the production models on a fresh checkout: many minutes)
    result = small_grounder().ground("scene01", text, noise="kinect", seed=0, true_ids=TrueIds())
    assert result.scene == "scene01"
    ids = result.true_ids

    def to_true(c: str) -> str:
        return parse_task_symbol(c).renamed(lambda a: ids.get(a) or a).name

    assert result.status == "grounded"
    assert sorted(to_true(c) for c in result.constraints) == expected


class _FakeToolkit:
    space = "full"

    def __init__(self, observation):
        self._observation = observation

    def observation(self, scene):
        return self._observation

    def scenes(self):
        return ["scene01"]


def test_eval_toolkit_with_noise_changes_only_the_observations(scene01):
    import pickle

    from lpmtool.evaluation.noise import NoisyToolkit
    from lpmtool.experiments.settings import EvalSettings

    assert EvalSettings.from_dict({**EvalSettings().to_dict(), "noise": "kinect"}).noise == "kinect"
    toolkit = pickle.loads(pickle.dumps(NoisyToolkit(_FakeToolkit(scene01), "kinect", 5)))
    assert toolkit.scenes() == ["scene01"] and toolkit.space == "full"
    assert np.array_equal(toolkit.observation("scene01").depth, apply_noise(scene01, "kinect", 5).depth,
                          equal_nan=True)
    with pytest.raises(BadInput):
        NoisyToolkit(_FakeToolkit(scene01), "kinekt")
