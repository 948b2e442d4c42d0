"""Perception elements on small synthetic scenes with known answers (no simulator, no ground truth)."""

from __future__ import annotations

import numpy as np
import pytest
from _perception_synth import BLUE, GREEN, ORANGE, RED, WHITE, YELLOW, Prim, SynthScene, demo_scene, render

from lpmtool.errors import BadInput, WorkFailed
from lpmtool.observation import Camera, Observation
from lpmtool.perception.bbox import axis_aligned_box, oriented_box
from lpmtool.perception.cloud import back_project
from lpmtool.perception.color import ColorDetector
from lpmtool.perception.geometry import GeometryDetector
from lpmtool.perception.label import CLASSES, LabelClassifier, crop
from lpmtool.perception.pose import Pose3Detector, Pose6Detector
from lpmtool.perception.region import region_of
from lpmtool.perception.segmentation import segment


@pytest.fixture(scope="module")
def demo():
    scene = demo_scene()
    obs, inst = render(scene)
    return scene, obs, inst, segment(obs)


def owner(inst: np.ndarray, pixels: np.ndarray) -> int:
    return int(np.bincount(inst.ravel()[pixels] + 1).argmax()) - 1


# -- point cloud ---------------------------------------------------------------------------------------------
def test_back_projection_puts_the_table_at_zero_and_keeps_pixels(demo):
    _, obs, inst, _ = demo
    cloud = back_project(obs)
    table = inst.ravel()[cloud.pixels] == -1
    z = cloud.points[table, 2]
    on_top = np.abs(z) < 0.01  # (the rest is the floor)
    assert on_top.sum() > 1000
    assert np.abs(z[on_top]).max() < 1e-5
    assert len(cloud.pixels) == np.isfinite(obs.depth).sum()


@pytest.mark.parametrize("depth, match", [
    (np.zeros((0, 0), np.float32), "empty"),
    (np.full((4, 6), np.nan, np.float32), "no valid"),
    (np.ones((5, 6), np.float32), "camera is"),
])
def test_bad_depth_is_bad_input(depth, match):
    cam = Camera(width=6, height=4, intrinsics=np.eye(3), extrinsics=np.eye(4))
    rgb = np.zeros((*depth.shape, 3), np.uint8) if depth.size else np.zeros((0, 0, 3), np.uint8)
    with pytest.raises(BadInput, match=match):
        back_project(Observation("bad", rgb, depth, cam))


# -- segmentation ------------------------------------------------------------------------------------------
def test_segmentation_finds_each_object_once(demo):
    scene, _, inst, seg = demo
    assert [c.id for c in seg.candidates] == ["c1", "c2", "c3", "c4"]
    owners = sorted(owner(inst, c.pixels) for c in seg.candidates)
    assert owners == [0, 1, 2, 3]
    for c in seg.candidates:
        assert (inst.ravel()[c.pixels] == owner(inst, c.pixels)).mean() > 0.98
    assert abs(seg.table.normal[2]) > 0.9999
    assert seg.table.y_range[0] < -0.6 and seg.table.y_range[1] > 0.6


def test_segmentation_uses_the_fitted_plane_not_z0():
    raised = SynthScene(prims=demo_scene().prims, eye=(-0.75, 0.0, 0.75))
    obs, _ = render(raised)
    # move the whole world 5 cm down: the camera sees the same image, the table is now at z = -0.05
    ext = obs.camera.extrinsics.copy()
    shift = np.eye(4)
    shift[2, 3] = 0.05
    cam = Camera(obs.camera.width, obs.camera.height, obs.camera.intrinsics, ext @ shift)
    seg = segment(Observation("shifted", obs.rgb, obs.depth, cam))
    assert seg.table.offset == pytest.approx(0.05, abs=1e-3)
    assert len(seg.candidates) == 4
    ball = max(seg.candidates, key=lambda c: c.local[:, 1].mean())  # the red ball is leftmost
    assert ball.local[:, 2].max() == pytest.approx(0.10, abs=0.01)


def test_no_table_is_work_failed():
    # a camera staring at a wall: no horizontal plane
    h, w = 60, 80
    k = np.array([[60.0, 0, w / 2], [0, 60.0, h / 2], [0, 0, 1]])
    ext = np.array([[0, -1, 0, 0], [0, 0, -1, 0], [1, 0, 0, 0], [0, 0, 0, 1.0]])  # looking along +x
    depth = np.full((h, w), 1.5, np.float32)
    obs = Observation("wall", np.zeros((h, w, 3), np.uint8), depth, Camera(w, h, k, ext))
    with pytest.raises(WorkFailed, match="no table"):
        segment(obs)


# -- colour ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("rgb, name", [(RED, "red"), (GREEN, "green"), (BLUE, "blue"), (YELLOW, "yellow"),
                                       (WHITE, "white"), (ORANGE, "orange")])
def test_hsv_colour_of_a_pixel(rgb, name):
    det = ColorDetector()
    img = np.array([[rgb, rgb]], np.uint8)
    out = det(img, [np.array([0, 1])])[0]
    assert out["color"] == name and out["color_scores"][name] == 1.0


def test_colour_scores_are_fractions_and_colours_of_the_demo(demo):
    scene, obs, inst, seg = demo
    det = ColorDetector()
    out = det(obs.rgb, [c.pixels for c in seg.candidates])
    expected = {0: "red", 1: "blue", 2: "green", 3: "yellow"}
    for c, o in zip(seg.candidates, out, strict=True):
        assert o["color"] == expected[owner(inst, c.pixels)]
        assert 0.99 <= sum(o["color_scores"].values()) <= 1.0 + 1e-6 or sum(o["color_scores"].values()) <= 1.0


# -- geometry -------------------------------------------------------------------------------------------------
SHAPES = [
    (Prim("sphere", (0.1, 0.0), (0.05,), RED), "sphere"),
    (Prim("sphere", (0.1, 0.2), (0.03,), GREEN), "sphere"),
    (Prim("cylinder", (0.1, 0.0), (0.04, 0.12), BLUE), "cylinder"),
    (Prim("cylinder", (0.0, -0.2), (0.035, 0.02), ORANGE), "cylinder"),  # a flat gear-like disk
    (Prim("box", (0.1, 0.0), (0.08, 0.12, 0.1), GREEN, yaw=0.4), "cuboid"),
    (Prim("box", (0.0, 0.2), (0.1, 0.1, 0.02), WHITE, yaw=0.3), "cuboid"),  # a flat square tile
    (Prim("box", (0.15, -0.1), (0.05, 0.05, 0.05), YELLOW, yaw=0.0), "cuboid"),
]


@pytest.mark.parametrize("prim, geometry", SHAPES, ids=[f"{p.kind}-{g}-{i}" for i, (p, g) in enumerate(SHAPES)])
def test_geometry_of_partial_views(prim, geometry):
    obs, _ = render(SynthScene(prims=[prim], width=480, height=360))
    (cand,) = segment(obs).candidates
    out = GeometryDetector().classify(cand.local)
    assert out["geometry"] == geometry, out
    assert abs(sum(out["geometry_scores"].values()) - 1) < 1e-3


# -- boxes, region, pose ------------------------------------------------------------------------------------
def test_boxes_and_pose_of_a_rotated_box():
    obs, _ = render(SynthScene(prims=[Prim("box", (0.1, 0.05), (0.06, 0.16, 0.08), RED, yaw=0.5)],
                               width=480, height=360))
    (cand,) = segment(obs).candidates
    lo, hi = axis_aligned_box(cand.local)
    assert lo[2] == 0.0 and hi[2] == pytest.approx(0.08, abs=0.002)
    box = oriented_box(cand.local)
    assert sorted(box.extent[:2]) == pytest.approx([0.06, 0.16], abs=0.01)
    yaw = (box.yaw - (0.5 + np.pi / 2)) % np.pi  # the long side is the box's y axis
    assert min(yaw, np.pi - yaw) < np.radians(4)
    assert box.center[:2] == pytest.approx([0.1, 0.05], abs=0.01)
    (pose,) = Pose6Detector()([box])
    q = pose["orientation"]
    assert np.linalg.norm(q) == pytest.approx(1.0) and q[0] == q[1] == 0.0
    (p3,) = Pose3Detector()([cand.local])
    assert p3["position"][2] == pytest.approx(0.04, abs=0.002)


def test_region_thirds_follow_the_robots_left():
    y_range = (-0.75, 0.75)
    assert region_of(0.5, y_range) == "left"
    assert region_of(-0.5, y_range) == "right"
    assert region_of(0.1, y_range) == "center"


# -- label MLP --------------------------------------------------------------------------------------------------
def _toy_crops(n: int, seed: int) -> tuple[np.ndarray, list[str]]:
    """Red squares are crackers boxes, blue disks chips cans, green anything is 'other'."""
    rng = np.random.default_rng(seed)
    xs, ys = [], []
    yy, xx = np.mgrid[0:32, 0:32]
    for i in range(n):
        img = np.zeros((32, 32, 3), np.uint8)
        s = rng.integers(8, 14)
        cx, cy = rng.integers(12, 20, size=2)
        label = CLASSES[[0, 1, 8][i % 3]]
        if label == "crackers_box":
            img[cy - s:cy + s, cx - s:cx + s] = RED
        elif label == "chips_can":
            img[(yy - cy) ** 2 + (xx - cx) ** 2 < s * s] = BLUE
        else:
            img[(yy - cy) ** 2 + (xx - cx) ** 2 < s * s] = GREEN
        xs.append(img)
        ys.append(label)
    return np.stack(xs), ys


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
def test_label_mlp_learns_a_toy_task_deterministically(tmp_path):
    x, y = _toy_crops(45, 0)
    a = LabelClassifier(random_state=3, max_iter=40).fit(x, y)
    b = LabelClassifier(random_state=3, max_iter=40).fit(x, y)
    xt, yt = _toy_crops(30, 1)
    pa, pb = a.predict_proba(xt), b.predict_proba(xt)
    assert np.array_equal(pa, pb)
    assert np.mean([CLASSES[i] for i in pa.argmax(1)] == np.array(yt)) > 0.9
    assert a.model_.hidden_layer_sizes == (256, 128, 64, 32)
    assert "sklearn" not in type(a.model_).__module__  # a numpy network: predicting imports no scikit-learn
    path = a.save(tmp_path / "m.npz")
    c = LabelClassifier.load(path)
    assert np.array_equal(c.predict_proba(xt), pa)


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
def test_the_numpy_network_predicts_exactly_what_scikit_learn_does():
    from sklearn.neural_network import MLPClassifier

    from lpmtool.perception.label import Network, features

    x, y = _toy_crops(30, 0)
    xf = features(np.asarray(x))
    mlp = MLPClassifier(hidden_layer_sizes=(16, 8), random_state=0, max_iter=20).fit(xf, y)
    net = Network.from_sklearn(mlp)
    xt = features(np.asarray(_toy_crops(12, 1)[0]))
    assert np.array_equal(net.predict_proba(xt), mlp.predict_proba(xt))
    assert list(net.classes_) == list(mlp.classes_)


def test_label_model_rejects_unknown_labels_and_bad_files(tmp_path):
    x, _ = _toy_crops(3, 0)
    with pytest.raises(BadInput, match="unknown label"):
        LabelClassifier().fit(x, ["crackers_box", "gearz", "other"])
    bad = tmp_path / "bad.npz"
    bad.write_text("not a model")
    with pytest.raises(BadInput, match="bad.npz: not an lpmtool model file.*lpmtool perception train"):
        LabelClassifier.load(bad)


def test_crop_masks_the_background(demo):
    _, obs, _, seg = demo
    c = crop(obs.rgb, seg.candidates[0].pixels)
    assert c.shape == (32, 32, 3) and c.dtype == np.uint8
    assert (c.reshape(-1, 3).sum(1) == 0).mean() > 0.1  # masked corners are black


def test_geometry_does_not_depend_on_the_batch(demo):
    _, _, _, seg = demo
    det = GeometryDetector()
    together = det([c.local for c in seg.candidates])
    alone = [det([c.local])[0] for c in seg.candidates]
    reversed_batch = det([c.local for c in reversed(seg.candidates)])[::-1]
    assert together == alone == reversed_batch
