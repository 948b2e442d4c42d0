"""Rendering: deterministic pixels, visible objects, metric depth on the table plane, robot-frame image axes."""

from __future__ import annotations

import numpy as np
import pytest

from lpmtool.observation import Observation
from lpmtool.world import (
    MIN_VISIBLE_PIXELS,
    generate_spec,
    get_ground_truth,
    get_observation,
    parse_spec,
    render,
)
from lpmtool.world.cache import render_path


@pytest.fixture(scope="module")
def small_scene():
    spec = generate_spec(5, seed=11)
    return spec, render(spec)


def _world_points(obs: Observation) -> np.ndarray:
    """Back-project every pixel's depth through K and the extrinsics: (H, W, 3) world points."""
    k = obs.camera.intrinsics
    rows, cols = np.mgrid[0:obs.camera.height, 0:obs.camera.width]
    z = obs.depth.astype(np.float64)
    cam = np.stack([(cols - k[0, 2]) / k[0, 0] * z, (rows - k[1, 2]) / k[1, 1] * z, z], -1)
    to_world = obs.camera.camera_to_world
    return cam @ to_world[:3, :3].T + to_world[:3, 3]


def test_same_spec_same_pixels(small_scene):
    spec, (obs, truth) = small_scene
    obs2, truth2 = render(spec)
    assert np.array_equal(obs.rgb, obs2.rgb)
    assert np.array_equal(obs.depth, obs2.depth, equal_nan=True)
    assert np.array_equal(truth.instance_mask, truth2.instance_mask)
    assert truth.objects == truth2.objects


def test_observation_types(small_scene):
    _, (obs, truth) = small_scene
    assert obs.rgb.shape == (480, 640, 3) and obs.rgb.dtype == np.uint8
    assert obs.depth.shape == (480, 640) and obs.depth.dtype == np.float32
    assert obs.camera.intrinsics.shape == (3, 3) and obs.camera.extrinsics.shape == (4, 4)
    assert truth.instance_mask.dtype == np.int32
    assert not hasattr(obs, "instance_mask")  # perception gets pixels and a camera only


def test_every_object_is_visible_in_the_mask(small_scene):
    spec, (_, truth) = small_scene
    assert [o.id for o in truth.objects] == [o.id for o in spec.objects]
    half = np.array(spec.table_size) / 2
    for i, (o, placed) in enumerate(zip(truth.objects, spec.objects, strict=True)):
        assert (truth.instance_mask == i).sum() == o.visible_pixels >= MIN_VISIBLE_PIXELS
        assert not o.occluded
        assert np.all(np.abs(o.position[:2]) < half)  # settled on the table, near where it was put down
        assert np.hypot(o.position[0] - placed.x, o.position[1] - placed.y) < 0.01
        assert abs(o.aabb[0][2]) < 0.002  # resting on the table top


def test_depth_back_projects_to_the_table_plane(small_scene):
    spec, (obs, truth) = small_scene
    pts = _world_points(obs)
    hx, hy = np.array(spec.table_size) / 2 - 0.03
    table = ((truth.instance_mask < 0) & np.isfinite(obs.depth) & (np.abs(pts[..., 0]) < hx)
             & (np.abs(pts[..., 1]) < hy) & (pts[..., 2] > -0.1))  # below the near edge the floor shows
    assert table.sum() > 50_000
    assert np.abs(pts[table][:, 2]).max() < 0.003
    for i, o in enumerate(truth.objects):  # object pixels lie inside their true box
        inside = pts[truth.instance_mask == i]
        lo, hi = np.array(o.aabb[0]) - 0.004, np.array(o.aabb[1]) + 0.004
        assert np.mean(np.all((inside >= lo) & (inside <= hi), axis=1)) > 0.97


def test_robots_left_is_image_left_and_near_is_image_bottom():
    spec = parse_spec({"id": "axes", "table": {"size": [0.7, 1.0]}, "objects": [
        {"id": "o1", "kind": "cube", "color": "red", "position": [0.0, 0.3]},   # robot's left
        {"id": "o2", "kind": "cube", "color": "blue", "position": [0.0, -0.3]},  # robot's right
        {"id": "o3", "kind": "cube", "color": "green", "position": [-0.25, 0.0]},  # near the robot
        {"id": "o4", "kind": "cube", "color": "white", "position": [0.25, 0.0]},  # far
    ]})
    obs, truth = render(spec)
    (lx, _), (rx, _), (_, near_row), (_, far_row) = (truth.pixel_centroid(i) for i in range(4))
    assert lx < obs.camera.width / 2 < rx
    assert near_row > far_row
    assert [o.region for o in truth.objects] == ["left", "right", "center", "center"]
    red = obs.rgb[truth.instance_mask == 0].astype(int).mean(axis=0)
    assert red[0] > red[1] + 80 and red[0] > red[2] + 80  # the left cube is the red one


def test_cache_writes_once_and_reads_back(small_scene, tmp_path, monkeypatch):
    monkeypatch.setenv("LPMTOOL_CACHE", str(tmp_path))
    spec, (obs, truth) = small_scene
    first = get_observation(spec)
    path = render_path(spec)
    assert path.is_file() and path.is_relative_to(tmp_path / "renders")
    stamp = path.stat().st_mtime_ns
    again = get_observation(spec)
    assert path.stat().st_mtime_ns == stamp
    assert np.array_equal(first.rgb, obs.rgb) and np.array_equal(again.rgb, obs.rgb)
    cached_truth = get_ground_truth(spec)
    assert cached_truth.objects == truth.objects
    assert np.array_equal(cached_truth.instance_mask, truth.instance_mask)


def test_a_damaged_cache_file_is_rendered_again(small_scene, tmp_path, monkeypatch):
    monkeypatch.setenv("LPMTOOL_CACHE", str(tmp_path))
    spec, (obs, _) = small_scene
    path = render_path(spec)
    path.parent.mkdir(parents=True)
    path.write_bytes(b"not a zip file")
    assert np.array_equal(get_observation(spec).rgb, obs.rgb)


@pytest.mark.slow
def test_every_object_of_the_committed_scenes_is_visible():
    from lpmtool.world import list_scenes, load_spec

    for scene in list_scenes():  # uses the render cache, as every consumer does
        spec, truth = load_spec(scene), get_ground_truth(scene)
        assert len(truth.objects) == spec.complexity
        for o, placed in zip(truth.objects, spec.objects, strict=True):
            assert o.occluded == placed.occluded
            assert o.visible_pixels >= MIN_VISIBLE_PIXELS or placed.occluded, f"{scene}: {o.id} hidden"


def test_a_table_past_the_100_object_one_gets_more_pixels_not_a_wider_view():
    from lpmtool.world.cache import render_key
    from lpmtool.world.generate import table_for
    from lpmtool.world.render import camera_for, camera_pose
    from lpmtool.world.spec import SceneSpec

    for n in (5, 20, 100):  # every committed scene and the paper's sizes: the 640×480 frame, the same cache key
        pose = camera_pose(table_for(n))
        assert (pose.width, pose.height) == (640, 480)
    small, big = camera_pose(table_for(100)), camera_pose(table_for(400))
    assert (big.width, big.height) == (1280, 960)
    assert (camera_pose(table_for(200)).width, camera_pose(table_for(200)).height) == (906, 680)
    # the same angle per pixel: the 400-object table (twice the side) is seen from twice as far with twice the
    # pixels across, so an object covers what it covers on the 100-object table
    k_small, k_big = camera_for(small).intrinsics, camera_for(big).intrinsics
    assert big.fov_deg == pytest.approx(small.fov_deg, abs=0.5)
    assert k_big[0, 0] == pytest.approx(2 * k_small[0, 0], rel=0.02)
    assert (k_big[0, 2], k_big[1, 2]) == (640.0, 479.0)
    # a cached render of a large world made with the 640×480 frame is not taken for the larger one's (the key
    # holds the frame's size past the 100-object table; below it the key, hence every cached render, is as before)
    import hashlib

    from lpmtool.world.catalogue import catalogue
    from lpmtool.world.render import RENDER_VERSION
    from lpmtool.world.textures import TEXTURE_VERSION

    def old_key(spec: SceneSpec) -> str:
        text = f"{spec.digest}/{catalogue().digest}/{RENDER_VERSION}/{TEXTURE_VERSION}"
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    for n in (20, 100, 400):
        spec = SceneSpec(id="t", table_size=table_for(n), objects=())
        assert (render_key(spec) == old_key(spec)) == (n <= 100)
