"""The label network's depth input: each candidate's height map in its crop's frame (`label.height_map`)."""

from __future__ import annotations

import numpy as np
import pytest

from lpmtool.perception.label import HEIGHT_SIZE, LabelClassifier, crop, height_map, height_maps

W = 64  # image width of the synthetic candidates


def _disk(cx: int, cy: int, r: int, top: float, profile: str) -> tuple[np.ndarray, np.ndarray]:
    """Flat pixels of a disk in a W×W image and their table-frame points: a dome (ball), a plateau (cube) or a
    ring around a lower floor (cup)."""
    yy, xx = np.mgrid[0:W, 0:W]
    d2 = (yy - cy) ** 2 + (xx - cx) ** 2
    inside = d2 < r * r
    pixels = np.flatnonzero(inside.ravel())
    rho = np.sqrt(d2.ravel()[pixels]) / r
    if profile == "dome":
        z = top * np.sqrt(np.clip(1 - rho ** 2, 0, 1))
    elif profile == "ring":
        z = np.where(rho > 0.75, top, 0.2 * top)
    else:
        z = np.full(len(pixels), top)
    local = np.column_stack([xx.ravel()[pixels] * 1e-3, yy.ravel()[pixels] * 1e-3, z])
    return pixels, local


def test_height_map_is_the_candidates_shape_scaled_to_its_top():
    ball = height_map(W, *_disk(30, 30, 12, 0.06, "dome"))
    cube = height_map(W, *_disk(30, 30, 12, 0.06, "plateau"))
    assert ball.shape == cube.shape == (HEIGHT_SIZE, HEIGHT_SIZE) and ball.dtype == np.float32
    assert ball.max() == pytest.approx(1.0) and cube.max() == pytest.approx(1.0) and ball.min() >= 0
    # a dome falls off towards its rim, a plateau does not: what the RGB crop of a uniform blob cannot show
    mid = HEIGHT_SIZE // 2
    assert ball[mid, mid] > 0.9 and ball[mid, mid + 5] < 0.8
    assert cube[mid, mid + 5] > 0.95
    assert ball[0, 0] == cube[0, 0] == 0.0  # outside the candidate: the table (masked, like the crop's black)
    # scaled to its top: the same shape twice as high gives the same map (the size features carry the size)
    pixels, local = _disk(30, 30, 12, 0.06, "dome")
    assert np.allclose(height_map(W, pixels, local * [1, 1, 2]), ball, atol=1e-6)


def test_height_map_depends_on_the_candidate_only_and_in_the_crops_frame():
    pixels, local = _disk(20, 40, 9, 0.05, "dome")
    other_pixels, other_local = _disk(50, 12, 8, 0.2, "plateau")
    alone = height_maps(W, [pixels], [local])
    both = height_maps(W, [pixels, other_pixels], [local, other_local])
    assert np.array_equal(alone[0], both[0])
    # the map covers the crop's square: the same object elsewhere in the image gives the same map
    moved = pixels + 7 * W + 3
    assert np.array_equal(height_map(W, moved, local), alone[0])
    # and where the crop has the candidate's pixels, the map has its heights (masked pixels are 0 in both)
    rgb = np.zeros((W, W, 3), np.uint8)
    rgb.reshape(-1, 3)[pixels] = 200
    c = crop(rgb, pixels, size=HEIGHT_SIZE)
    assert np.array_equal(c[..., 0] > 0, alone[0] > 0)
    assert height_maps(W, [], []).shape == (0, HEIGHT_SIZE, HEIGHT_SIZE)


def _toy(n: int, seed: int):
    """Uniformly red disks: domes are balls, plateaus cubes, rings cups; only the height map tells them apart."""
    rng = np.random.default_rng(seed)
    xs, hs, sh, ys = [], [], [], []
    for i in range(n):
        profile = ("dome", "plateau", "ring")[i % 3]
        pixels, local = _disk(int(rng.integers(25, 40)), int(rng.integers(25, 40)), int(rng.integers(8, 14)),
                              float(rng.uniform(0.04, 0.08)), profile)
        rgb = np.zeros((W, W, 3), np.uint8)
        rgb.reshape(-1, 3)[pixels] = (200, 30, 30)
        xs.append(crop(rgb, pixels))
        hs.append(height_map(W, pixels, local))
        sh.append((0.6, 0.6, 0.6))
        ys.append(("ball", "cube", "cup")[i % 3])
    return np.stack(xs), np.asarray(sh, np.float32), np.stack(hs), ys


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
def test_a_height_model_tells_shapes_apart_deterministically_and_mirror_invariantly(tmp_path):
    x, sh, hm, y = _toy(60, 0)
    params = {"hidden_layer_sizes": (32,), "max_iter": 60}
    a = LabelClassifier(random_state=1, **params).fit(x, y, shapes=sh, heights=hm)
    b = LabelClassifier(random_state=1, **params).fit(x, y, shapes=sh, heights=hm)
    xt, sht, hmt, yt = _toy(30, 1)
    pa = a.predict_proba(xt, sht, hmt)
    assert np.array_equal(pa, b.predict_proba(xt, sht, hmt))
    from lpmtool.perception.label import CLASSES

    assert np.mean(np.array([CLASSES[i] for i in pa.argmax(1)]) == np.array(yt)) > 0.9
    # test-time mirror averaging: an object and its mirror image get the same label scores
    assert np.allclose(a.predict_proba(xt[:, :, ::-1], sht, hmt[:, :, ::-1]), pa, atol=1e-12)
    assert a.uses_height and a.metadata["features"] == 3
    with pytest.raises(ValueError, match="height_maps"):
        a.predict_proba(xt, sht)
    loaded = LabelClassifier.load(a.save(tmp_path / "h.npz"))
    assert loaded.uses_height and np.array_equal(loaded.predict_proba(xt, sht, hmt), pa)


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
def test_a_model_without_heights_predicts_as_before():
    """A saved model of the previous input (crop + size) ignores the depth: its labels do not change."""
    x, sh, hm, y = _toy(30, 0)
    old = LabelClassifier(random_state=0, hidden_layer_sizes=(16,), max_iter=20).fit(x, y, shapes=sh)
    assert not old.uses_height and old.metadata["features"] == 2
    assert np.array_equal(old.predict_proba(x, sh), old.predict_proba(x, sh, hm))


@pytest.mark.slow
def test_training_crops_carry_each_crops_height_map_deterministically():
    from lpmtool.evaluation.label_training import training_crops

    a = training_crops(1, seed=2, noise=())
    b = training_crops(1, seed=2, noise=())
    n = len(a.labels)
    assert n >= 5 and a.heights.shape == (n, HEIGHT_SIZE, HEIGHT_SIZE) and a.crops.shape[0] == n
    assert np.array_equal(a.heights, b.heights) and np.array_equal(a.crops, b.crops)
    assert np.allclose(a.heights.reshape(n, -1).max(1), 1.0)  # every object stands above the table
    assert len(a.visible) == len(a.scenes) == n and set(a.scenes.tolist()) == {0}
    # occlusion augmentation: partly hidden copies of some of the segmented objects, each after its frame's
    # candidates, labelled like its object
    assert np.array_equal(a.occluded, b.occluded) and 0 < a.occluded.sum() < n
    assert a.info["occluded_crops"] == int(a.occluded.sum())
    assert set(a.groups[a.occluded].tolist()) <= set(a.groups[~a.occluded].tolist())
    plain = training_crops(1, seed=2, noise=(), occluded=0.0)
    assert np.array_equal(plain.crops, a.crops[~a.occluded]) and not plain.occluded.any()
    # a validation set: the same extraction from another seed base gives other scenes
    v = training_crops(1, seed=2, noise=(), seed_base=300_000)
    assert v.info["seed_base"] == 300_000 and not np.array_equal(v.crops[:5], a.crops[:5])


@pytest.mark.slow
def test_training_piles_give_crops_of_pure_candidates_only(monkeypatch):
    """Clutter piles join the tidy scenes through the same extraction; a candidate that holds two touching objects
    (its matched object owns less than MIN_PURITY of its pixels) gives no crop. (The committed pile clutter01
    stands in for a generated training pile: no physics in a unit test.)"""
    from lpmtool import world
    from lpmtool.evaluation import label_training
    from lpmtool.evaluation.matching import match_objects

    pile = world.load_spec("clutter05")
    monkeypatch.setattr(label_training, "clutter_training_spec", lambda seed: pile)
    assert label_training.spec_is_clutter(pile) and not label_training.spec_is_clutter(world.load_spec("scene01"))
    obs, gt = world.get_observation("clutter05"), world.get_ground_truth("clutter05")
    wm, _ = label_training._candidates_world_model(obs)
    purity = label_training._purity(wm, gt)
    matched = match_objects(wm, gt)
    visible = [c for c in matched if gt.object(matched[c]).visible_pixels >= label_training.MIN_VISIBLE]
    for threshold in (label_training.MIN_PURITY, 0.99):
        monkeypatch.setattr(label_training, "MIN_PURITY", threshold)
        data = label_training.training_crops(0, seed=0, noise=(), occluded=0.0, clutter=1)
        pure = [c for c in visible if purity[c] >= threshold]
        assert data.info["crops_per_condition"] == {"clutter:none": len(pure)} and len(data.labels) == len(pure)
    assert 0 < len(pure) < len(visible)  # clutter05 holds candidates of two touching objects


def test_size_features_are_the_percentiles_numpy_gives():
    """`shape_features` takes its robust extents from one partition, not `np.percentile`: the same floats."""
    from lpmtool.perception.label import _percentiles, shape_features

    rng = np.random.default_rng(0)
    for n in (1, 2, 3, 7, 50, 51, 323, 2479):
        cols = rng.normal(size=(n, 3))
        assert np.array_equal(_percentiles(cols, (2, 98)), np.percentile(cols, [2, 98], axis=0))
    pts = rng.normal(size=(400, 3)) * [0.05, 0.02, 0.03] + [0.3, -0.1, 0.04]
    xy = pts[:, :2] - pts[:, :2].mean(axis=0)
    proj = xy @ np.linalg.eigh(xy.T @ xy)[1]
    lo, hi = np.percentile(proj, [2, 98], axis=0)
    expected = np.array([(hi[1] - lo[1]) * 10, (hi[0] - lo[0]) * 10, np.percentile(pts[:, 2], 98) * 10], np.float32)
    got = shape_features([pts, pts[:2]])
    assert np.array_equal(got[0], expected) and np.array_equal(got[1], np.zeros(3, np.float32))


def test_an_occluded_view_keeps_one_side_of_a_straight_edge():
    from lpmtool.evaluation.label_training import occluded_view

    pixels, _ = _disk(30, 30, 12, 0.05, "dome")
    for seed in range(20):
        rows = occluded_view(pixels, W, np.random.default_rng(seed), keep=(0.4, 0.8))
        assert 0.38 * len(pixels) <= len(rows) <= 0.82 * len(pixels)
        assert np.array_equal(rows, occluded_view(pixels, W, np.random.default_rng(seed), keep=(0.4, 0.8)))
        # what is hidden is one connected side: the kept pixels' mean is off the centre, towards one edge
        r, c = np.divmod(pixels[rows], W)
        assert np.hypot(r.mean() - 30, c.mean() - 30) > 1.5


def test_subnormal_weights_are_flushed_without_changing_the_output():
    """Weights that only the L2 penalty moves decay into subnormals (slow arithmetic); the network drops them."""
    from lpmtool.perception.label import Network

    rng = np.random.default_rng(0)
    w1 = rng.normal(size=(40, 8)).astype(np.float32)
    w1[30:] = np.float32(1e-41)  # subnormal in float32
    w2 = rng.normal(size=(8, 3)).astype(np.float32)
    net = Network([w1, w2], [np.zeros(8, np.float32), np.zeros(3, np.float32)], ["a", "b", "c"])
    assert not np.any((net.coefs_[0] != 0) & (np.abs(net.coefs_[0]) < np.finfo(np.float32).tiny))
    assert np.array_equal(net.coefs_[0][:30], w1[:30])
    x = rng.random((5, 40)).astype(np.float32)
    h = np.maximum(x @ w1, 0)
    expected = np.exp(h @ w2 - (h @ w2).max(1, keepdims=True))
    assert np.allclose(net.predict_proba(x), expected / expected.sum(1, keepdims=True), rtol=1e-6)
