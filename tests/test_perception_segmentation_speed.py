"""Segmentation's faster paths give exactly what the plain ones give.

Each rewrite for speed (issue 16: blocked float32 passes, the product in `snap_depth`, cv2 steps for the flying
pixels, the flat link test in `_components`, grouping by runs) has its plain definition here, and both run on
the same inputs; and three corpus scenes, clean and through the Kinect model, still segment to the stored
outputs (pixels of every candidate, the pixels above the table, the table plane) of the code before the
rewrite.
"""

from __future__ import annotations

import hashlib

import cv2
import numpy as np
import pytest
from _perception_synth import demo_scene, render

from lpmtool.errors import BadInput
from lpmtool.observation import DEPTH_UNIT, Observation, snap_depth
from lpmtool.perception.cloud import camera_rays, validate_observation
from lpmtool.perception.clustering import _components, _group
from lpmtool.perception.segmentation import SEGMENTATION_PARAMS, _above_table, segment

# the code before the rewrite, on scenes/<scene>.json (clean, and `apply_noise(·, "kinect", 0)`)
STORED = {
    "scene01:none": {"candidates": 15, "pixels": "2a1f581c75ac852d", "above": "de637b52e7e4161a", "plane": [-3.295145841893354e-05, 2.071179145340457e-06, 0.9999999994549558, -1.3384330541152452e-06], "x_range": [-0.3497213846169323, 0.3489965439417988], "y_range": [-0.49554503150742213, 0.49711582123534476], "noise": 6.565287611129758e-05, "inliers": 2687},  # noqa: E501
    "scene01:kinect": {"candidates": 15, "pixels": "3d1192232961255f", "above": "6f050c37ab68fc11", "plane": [-6.0315279318234125e-05, -2.0508140409246483e-05, 0.9999999979707416, -3.052213584867638e-05], "x_range": [-0.3500777896135255, 0.3354832298627804], "y_range": [-0.49475948843431466, 0.4942557387598582], "noise": 0.0014863690281055318, "inliers": 2566},  # noqa: E501
    "scene07:none": {"candidates": 16, "pixels": "b856468e83ce5376", "above": "9c8aea1ecb724fdb", "plane": [-2.8039072579333365e-05, -1.2155078219570054e-05, 0.9999999995330322, -3.779104065576128e-06], "x_range": [-0.3497213844786422, 0.34899654375054834], "y_range": [-0.4972370385471295, 0.4952062762279053], "noise": 6.883175887070485e-05, "inliers": 2518},  # noqa: E501
    "scene07:kinect": {"candidates": 16, "pixels": "0dfc0c5145faea89", "above": "3cef6cc79c747e0e", "plane": [0.00012563786173386133, -9.58508543139105e-06, 0.9999999920616268, -3.2408086841421734e-05], "x_range": [-0.3498060834395876, 0.33562034520928336], "y_range": [-0.4965298295440349, 0.49511124317163], "noise": 0.0015475356950151833, "inliers": 2384},  # noqa: E501
    "clutter02:none": {"candidates": 15, "pixels": "6435f78d18d0db51", "above": "77dca6215e2f3cde", "plane": [-2.65309623317137e-06, 7.844943435076406e-06, 0.9999999999657089, -2.5572681669555146e-06], "x_range": [-0.34972138322761304, 0.34899654249610496], "y_range": [-0.495583947304314, 0.4972169942645066], "noise": 6.607922649921336e-05, "inliers": 2372},  # noqa: E501
    "clutter02:kinect": {"candidates": 13, "pixels": "9cda5827c7b9730c", "above": "245a60e394f7453e", "plane": [7.744744200747411e-05, -8.735237509131703e-05, 0.9999999931857282, 9.2978639670944e-06], "x_range": [-0.350014068271237, 0.3362903200468691], "y_range": [-0.49565801122991177, 0.4968113404205268], "noise": 0.0015171191775674249, "inliers": 2244},  # noqa: E501
}


def _digest(seg) -> dict:
    h = hashlib.sha256()
    for c in seg.candidates:
        h.update(c.id.encode())
        h.update(np.ascontiguousarray(c.pixels, dtype=np.int64).tobytes())
    t = seg.table
    return {"candidates": len(seg.candidates), "pixels": h.hexdigest()[:16],
            "above": hashlib.sha256(np.ascontiguousarray(seg.above, dtype=np.int64).tobytes()).hexdigest()[:16],
            "plane": [float(v) for v in t.normal] + [float(t.offset)], "x_range": list(t.x_range),
            "y_range": list(t.y_range), "noise": float(t.noise), "inliers": int(t.inliers)}


@pytest.mark.parametrize("scene", ["scene01", "scene07", "clutter02"])
def test_corpus_scenes_segment_to_the_stored_outputs(scene):
    from lpmtool import world
    from lpmtool.paths import scenes_dir
    from lpmtool.world.noise import apply_noise

    clean = world.get_observation(world.load_spec(scenes_dir() / f"{scene}.json"))
    for noise, observation in (("none", clean), ("kinect", apply_noise(clean, "kinect", 0))):
        # the piles' stored outputs are those before touching objects were separated (issue 25.2): compared
        # without it; the corpus scenes' with it (it leaves objects standing apart as they were)
        params = {"separate": 0} if scene.startswith("clutter") else None
        got, want = _digest(segment(observation, params)), STORED[f"{scene}:{noise}"]
        for key in ("candidates", "pixels", "above", "inliers"):
            assert got[key] == want[key], (scene, noise, key)
        for key in ("plane", "x_range", "y_range", "noise"):  # the fit's floats: equal bar the last bits of
            assert np.allclose(got[key], want[key], rtol=0, atol=1e-12), (scene, noise, key)  # another BLAS


def _snap_by_division(depth: np.ndarray, unit: float = DEPTH_UNIT) -> np.ndarray:
    units = np.asarray(depth).astype(np.float64)
    with np.errstate(invalid="ignore"):
        np.divide(units, unit, out=units)
        np.rint(units, out=units)
    out = units.astype(np.float32)
    out *= np.float32(unit)
    return out


def test_snap_depth_equals_the_division_on_any_float32():
    rng = np.random.default_rng(0)
    half = ((rng.integers(0, 30000, 200_000) + 0.5) * DEPTH_UNIT).astype(np.float32)  # near ties
    bits = rng.integers(0, 2**32, 400_000, dtype=np.uint64).astype(np.uint32).view(np.float32)  # any pattern
    cases = [rng.uniform(0, 6, (480, 640)).astype(np.float32), bits, bits[::3],
             np.concatenate([half, np.nextafter(half, np.float32(0)), np.nextafter(half, np.float32(9))]),
             np.array([np.nan, np.inf, -np.inf, 0.0, -0.0, 3.4e38, 1e-40, -1.0], np.float32),
             rng.uniform(0, 6, 1000), np.zeros((0, 4), np.float32)]
    for unit in (DEPTH_UNIT, 0.001):
        for depth in cases:
            with np.errstate(over="ignore", invalid="ignore"):
                got, want = snap_depth(depth, unit), _snap_by_division(depth, unit)
            assert got.dtype == want.dtype == np.float32 and got.shape == want.shape
            assert np.array_equal(got, want, equal_nan=True)
            assert np.array_equal(np.signbit(got), np.signbit(want))


def _components_dense(depth: np.ndarray, intrinsics: np.ndarray, pixels: np.ndarray, link: float) -> np.ndarray:
    """The link test on whole rows and the pass-by-pass attachment, as segmentation first wrote them."""
    h, w = depth.shape
    r0, r1 = int(pixels[0]) // w, int(pixels[-1]) // w + 1
    rows = r1 - r0
    loc = pixels - r0 * w
    valid = np.zeros(rows * w, dtype=bool)
    valid[loc] = True
    valid = valid.reshape(rows, w)
    k = np.asarray(intrinsics, dtype=np.float64)
    fx, fy, cx, cy = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
    z = np.where(valid, depth[r0:r1], 0).astype(np.float32, copy=False)
    a = ((np.arange(w) - cx) / fx).astype(np.float32)
    b = ((np.arange(r0, r1) - cy) / fy).astype(np.float32)[:, None]
    limit = np.float32(link * link)
    dz = z[:, 1:] - z[:, :-1]
    dx = dz * a[:-1] + z[:, 1:] * np.float32(1.0 / fx)
    right = (dx * dx + dz * dz * (b * b + 1) < limit) & valid[:, 1:] & valid[:, :-1]
    dz = z[1:] - z[:-1]
    dy = dz * b[:-1] + z[1:] * np.float32(1.0 / fy)
    down = (dy * dy + dz * dz * (a * a + 1) < limit) & valid[1:] & valid[:-1]
    broken = np.zeros((rows, w), dtype=bool)
    for cut, there in ((valid[:, 1:] & valid[:, :-1] & ~right, ((slice(None), slice(1, None)),
                                                                (slice(None), slice(None, -1)))),
                       (valid[1:] & valid[:-1] & ~down, ((slice(1, None),), (slice(None, -1),)))):
        for at in there:
            broken[at] |= cut
    _, lab = cv2.connectedComponents((valid & ~broken).view(np.uint8), connectivity=4, ltype=cv2.CV_32S)
    lab = lab.ravel()
    link_r = np.zeros((rows, w), dtype=bool)
    link_r[:, :-1] = right
    link_d = np.zeros((rows, w), dtype=bool)
    link_d[:-1] = down
    link_r, link_d = link_r.ravel(), link_d.ravel()
    todo = np.flatnonzero(valid & broken)
    for _ in range(4):
        todo = todo[lab[todo] == 0]
        found = np.zeros(todo.size, dtype=lab.dtype)
        for nb, linked in ((todo + 1, link_r[todo]), (todo - 1, link_r[todo - 1] & (todo % w > 0)),
                           (todo + w, link_d[todo]), (todo - w, link_d[todo - w] & (todo >= w))):
            value = lab[np.clip(nb, 0, lab.size - 1)]
            take = (found == 0) & linked & (value > 0)
            found[take] = value[take]
        lab[todo] = found
    return lab[loc].astype(np.int64) - 1


def _partition(labels: np.ndarray) -> list[int]:
    """Labels renumbered by first appearance (−1 kept): equal for equal partitions."""
    seen: dict[int, int] = {}
    return [-1 if v < 0 else seen.setdefault(v, len(seen)) for v in labels.tolist()]


def _rough_depth(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    """Boxes at a few depths on a tilted background, with speckle and holes: many cut links."""
    h, w = shape
    d = (1.0 + 0.002 * np.arange(h)[:, None] + 0.0005 * np.arange(w)[None, :]).astype(np.float32)
    for _ in range(8):
        r, c = rng.integers(0, h), rng.integers(0, w)
        d[r:r + rng.integers(2, 20), c:c + rng.integers(2, 20)] = np.float32(rng.uniform(0.5, 1.2))
    d += rng.normal(0, 0.003, shape).astype(np.float32)
    d[rng.random(shape) < 0.02] = np.nan
    return d


def test_components_equal_the_whole_row_definition():
    rng = np.random.default_rng(5)
    obs, _ = render(demo_scene())
    for _ in range(25):
        h, w = obs.camera.height, obs.camera.width
        depth = _rough_depth(rng, (h, w))
        keep = (rng.random(h * w) < rng.uniform(0.2, 0.9)) & np.isfinite(depth.ravel())
        rows = sorted(rng.integers(0, h, 2))
        keep.reshape(h, w)[: rows[0]] = False
        keep.reshape(h, w)[rows[1] + 1:] = False
        pixels = np.flatnonzero(keep)
        if not len(pixels):
            continue
        link = float(rng.choice([0.004, 0.012, 0.05]))
        got = _components(depth, obs.camera, pixels, link)
        assert _partition(got) == _partition(_components_dense(depth, obs.camera.intrinsics, pixels, link))


def test_flying_pixels_in_row_blocks_equal_the_whole_image_test():
    from test_perception_filters import _depth, _flying_dense

    from lpmtool.perception.depth_conditioning import _FLY_ROWS, _flying_pixels

    rng = np.random.default_rng(8)
    for rows in (2 * _FLY_ROWS + 3, _FLY_ROWS + 1, _FLY_ROWS + 2, 3, 2):
        depth = _depth(rng, (rows, 23))
        assert np.array_equal(_flying_pixels(depth, 0.02), _flying_dense(depth, 0.02))


def test_filling_the_holes_of_depth_without_a_mask_equals_the_masked_fill():
    from test_perception_filters import _depth

    from lpmtool.perception.depth_conditioning import _fill_at, _fill_holes

    rng = np.random.default_rng(9)
    for trial in range(20):
        depth = _depth(rng, (30 + trial, 41))
        for passes in (1, 3):
            a, b = depth.copy(), depth.copy()
            holes = ~(b > 0)
            _fill_at(a, np.flatnonzero(~(a > 0)), passes)
            _fill_holes(b, holes, passes)
            assert np.array_equal(a, b, equal_nan=True) and np.array_equal(holes, ~(b > 0))


def _group_by_sort(labels: np.ndarray, min_pixels: float) -> list[list[int]]:
    labelled = np.flatnonzero(labels >= 0)
    if not len(labelled):
        return []
    order = labelled[np.argsort(labels[labelled], kind="stable")]
    ends = np.cumsum(np.bincount(labels[labelled]))
    return [order[a:b].tolist() for a, b in zip(np.r_[0, ends[:-1]], ends, strict=True) if b - a >= min_pixels]


def test_grouping_by_runs_equals_a_stable_sort():
    rng = np.random.default_rng(1)
    for trial in range(400):
        n, k = int(rng.integers(1, 300)), int(rng.integers(1, 12))
        labels = rng.integers(-1, k, n).astype(np.int32)
        if trial % 2:
            labels = np.repeat(labels[: n // 4 + 1], 4)[:n]  # long runs, as in raster order
        min_pixels = float(rng.integers(0, 30))
        spans, order = _group(labels, min_pixels)
        assert [order[a:b].tolist() for a, b in spans.tolist()] == _group_by_sort(labels, min_pixels)


def test_above_table_equals_the_whole_image_test():
    obs, _ = render(demo_scene())
    seg = segment(obs)
    p = dict(SEGMENTATION_PARAMS)
    centre, rays = camera_rays(obs.camera)
    rays = rays.astype(np.float32)
    t = seg.table
    base = t.rotation @ (centre - t.origin)
    depth = np.asarray(seg.depth, dtype=np.float32).ravel()
    coords = []
    with np.errstate(invalid="ignore"):
        for axis in range(3):
            r = t.rotation[axis]
            slope = rays[:, 0] * np.float32(r[0]) + rays[:, 1] * np.float32(r[1]) + rays[:, 2] * np.float32(r[2])
            coords.append(depth * slope + np.float32(base[axis]))
        m = p["extent_margin"]
        want = np.flatnonzero((coords[2] > p["min_height"]) & (coords[2] < p["max_height"])
                              & (coords[0] > t.x_range[0] - m) & (coords[0] < t.x_range[1] + m)
                              & (coords[1] > t.y_range[0] - m) & (coords[1] < t.y_range[1] + m))
    from dataclasses import replace

    assert len(want) and np.array_equal(_above_table(replace(obs, depth=seg.depth), t, p), want)


def test_a_frame_with_one_valid_depth_is_perceivable_and_none_is_bad_input():
    obs, _ = render(demo_scene())
    depth = np.full(obs.depth.shape, np.nan, dtype=np.float32)
    depth.ravel()[7] = 1.0  # not one of the pixels tried first
    validate_observation(Observation("one", obs.rgb, depth, obs.camera))
    depth.ravel()[7] = np.inf
    with pytest.raises(BadInput, match="no valid"):
        validate_observation(Observation("none", obs.rgb, depth, obs.camera))


def test_conditioning_works_on_any_memory_layout_and_leaves_the_input_alone():
    from dataclasses import replace

    from lpmtool.perception.segmentation import condition_depth
    from lpmtool.world.noise import apply_noise

    obs, _ = render(demo_scene())
    noisy = apply_noise(obs, "kinect", 0)
    want, _ = condition_depth(noisy, 0.0)
    fortran = np.asfortranarray(noisy.depth)
    for in_place in (False, True):
        got, _ = condition_depth(replace(noisy, depth=fortran), 0.0, in_place=in_place)
        assert np.array_equal(got, want, equal_nan=True)
    assert np.array_equal(fortran, noisy.depth, equal_nan=True)
    assert not np.array_equal(want, noisy.depth, equal_nan=True)  # it did filter something
