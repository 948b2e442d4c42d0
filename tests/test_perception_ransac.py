"""The table's RANSAC fit: a real hypothesise-and-score fit, deterministic (Open3D's threaded `segment_plane`
returned different planes for the same points from call to call, which moved pixels on a noisy frame)."""

from __future__ import annotations

import numpy as np
import pytest
from _perception_synth import demo_scene, render

from lpmtool.errors import WorkFailed
from lpmtool.perception.segmentation import ransac_plane, segment
from lpmtool.world.noise import apply_noise


def _tilted_plane_with_clutter(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    normal = np.array([0.05, -0.03, 1.0])
    normal /= np.linalg.norm(normal)
    xy = rng.uniform(-0.5, 0.5, size=(2400, 2))
    z = -(normal[0] * xy[:, 0] + normal[1] * xy[:, 1] + 0.02) / normal[2]
    plane = np.column_stack([xy, z + rng.normal(0, 0.001, len(z))])
    clutter = rng.uniform([-0.5, -0.5, 0.0], [0.5, 0.5, 0.2], size=(600, 3))  # 20% outliers: objects
    return np.concatenate([plane, clutter]), normal


def test_ransac_finds_the_plane_among_outliers_and_is_deterministic():
    points, normal = _tilted_plane_with_clutter()
    n1, d1, inliers = ransac_plane(points, 0.004, 300)
    assert abs(abs(float(n1 @ normal)) - 1) < 1e-3  # within ~2.5° before least squares
    assert inliers >= 0.9 * 2400
    n2, d2, _ = ransac_plane(points, 0.004, 300)
    assert np.array_equal(n1, n2) and d1 == d2
    assert not np.array_equal(ransac_plane(points, 0.004, 300, seed=1)[0], n1)  # the seed is used


def test_ransac_rejects_degenerate_input():
    with pytest.raises(WorkFailed):
        ransac_plane(np.zeros((2, 3)), 0.004, 10)
    with pytest.raises(WorkFailed, match="collinear"):
        ransac_plane(np.column_stack([np.arange(10.0), np.zeros(10), np.zeros(10)]), 0.004, 20)


def test_segmenting_a_noisy_frame_twice_gives_the_same_table_and_candidates():
    obs, _ = render(demo_scene())
    noisy = apply_noise(obs, "kinect", seed=0)
    runs = [segment(noisy) for _ in range(3)]
    for s in runs[1:]:
        assert np.array_equal(s.table.normal, runs[0].table.normal)
        assert [c.pixels.tolist() for c in s.candidates] == [c.pixels.tolist() for c in runs[0].candidates]
    assert runs[0].table.normal[2] > 0.999
