"""Step 5 of the registration (the flips) and the free-space test: a lying bottle registered end for end, as on
the clutter piles, is turned the right way round; a placed model in space the camera saw through is counted."""

from __future__ import annotations

import numpy as np
import pytest

from lpmtool.evaluation.pose import rotation_error_deg
from lpmtool.perception.bbox import oriented_box
from lpmtool.perception.icp import _rodrigues
from lpmtool.perception.registration import (
    Registration,
    View,
    _rz,
    check_flips,
    flip_turns,
    register_many,
    rotation_to_quaternion,
)
from lpmtool.perception.shape_models import library
from lpmtool.shape_library import sample_surface
from lpmtool.world.catalogue import catalogue
from lpmtool.world.render import object_mesh
from tests.test_perception_registration import EYE, one_sided_cloud

LYING = _rz(0.6) @ _rodrigues(np.array([np.pi / 2, 0.0, 0.0]))  # on its side, its axis along the table
CENTRE = np.array([0.05, -0.05, 0.029])


class _Camera:
    """A 320x240 pinhole camera at `EYE` looking at the origin (OpenCV axes)."""

    width, height = 320, 240
    intrinsics = np.array([[400.0, 0.0, 160.0], [0.0, 400.0, 120.0], [0.0, 0.0, 1.0]])

    def __init__(self) -> None:
        forward = -EYE / np.linalg.norm(EYE)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        rot = np.stack([right, down, forward])
        self.extrinsics = np.eye(4)
        self.extrinsics[:3, :3], self.extrinsics[:3, 3] = rot, -rot @ EYE


class _Table:
    """The table frame is the world frame."""

    rotation, origin = np.eye(3), np.zeros(3)


def _depth(kind: str, rotation: np.ndarray, translation: np.ndarray, camera: _Camera) -> np.ndarray:
    """z-depth of the table plane (z = 0) with the object in front of it (its surface splatted 3x3)."""
    k, ext = camera.intrinsics, camera.extrinsics
    v, u = np.mgrid[0:camera.height, 0:camera.width]
    rays = np.stack([(u - k[0, 2]) / k[0, 0], (v - k[1, 2]) / k[1, 1], np.ones_like(u, float)], axis=-1)
    world_rays = rays @ ext[:3, :3]  # camera-z-normalised rays in the world frame
    depth = -EYE[2] / world_rays[..., 2]  # where each ray meets z = 0
    depth[world_rays[..., 2] >= 0] = np.nan
    mesh = object_mesh(catalogue().kind(kind), 1.0)
    pts, _ = sample_surface(mesh.vertices, mesh.indices.astype(np.int64), 40000, np.random.default_rng(0))
    cam = (pts @ rotation.T + translation) @ ext[:3, :3].T + ext[:3, 3]
    px = np.rint(k[0, 0] * cam[:, 0] / cam[:, 2] + k[0, 2]).astype(int)
    py = np.rint(k[1, 1] * cam[:, 1] / cam[:, 2] + k[1, 2]).astype(int)
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            x, y = px + dx, py + dy
            ok = (x >= 0) & (x < camera.width) & (y >= 0) & (y < camera.height)
            np.minimum.at(depth, (y[ok], x[ok]), cam[ok, 2])
    return depth


@pytest.fixture(scope="module")
def bottle_view() -> View:
    camera = _Camera()
    return View.of(camera, _Table(), _depth("bleach_cleanser", LYING, CENTRE, camera))


def test_the_free_space_test_counts_surface_where_the_camera_saw_the_table(bottle_view):
    model = library()["bleach_cleanser"]
    at_truth = bottle_view.free_space(model, LYING, CENTRE, 1.0)
    beside = bottle_view.free_space(model, LYING, CENTRE + np.array([0.0, 0.12, 0.0]), 1.0)
    assert at_truth < 0.03
    assert beside > 0.4


def test_a_bottle_registered_end_for_end_is_turned_round(bottle_view):
    """The failure seen on the piles: a lying bottle's points fitted by the model the wrong way round and slid
    along its axis. The flips refine the turned model, and the free space decides."""
    model = library()["bleach_cleanser"]
    points = one_sided_cloud("bleach_cleanser", LYING, CENTRE)
    assert len(flip_turns(model)) == 1
    wrong_rotation = LYING @ flip_turns(model)[0]
    wrong = register_many([(points, oriented_box(points), ["bleach_cleanser"], ())], flips=False)[0]
    wrong = Registration(kind="bleach_cleanser", rotation=wrong_rotation,
                         translation=CENTRE + 0.04 * LYING[:, 2], scale=1.0, residual=wrong.residual + 0.001)
    fixed, again = (check_flips([(points, oriented_box(points), wrong)], view=bottle_view)[0] for _ in range(2))
    assert np.linalg.norm(fixed.translation - CENTRE) < 0.003
    assert rotation_error_deg(fixed.quaternion, rotation_to_quaternion(LYING), "bleach_cleanser") < 3.0
    assert np.array_equal(fixed.rotation, again.rotation) and np.array_equal(fixed.translation, again.translation)


def test_only_turns_that_the_symmetries_do_not_absorb_are_tried():
    models = library()
    assert flip_turns(models["crackers_box"]) == [] and flip_turns(models["ball"]) == []
    assert flip_turns(models["chips_can"]) == []  # a can is the same either end up
    assert len(flip_turns(models["cup"])) == 1  # open at one end: end for end


def test_the_global_registration_finds_a_lying_can_without_a_seed_and_twice_the_same():
    """FPFH + RANSAC (Open3D, seeded) on a lying can's one-sided points: a rough pose that the ICP refines to the
    truth, and bit for bit the same poses on a second run."""
    from lpmtool.perception.global_registration import global_poses
    from lpmtool.perception.icp import _icp_batch, _Job
    from lpmtool.perception.registration import FINE_ITERATIONS

    model = library()["master_chef_can"]
    lying = _rz(0.3) @ _rodrigues(np.array([0.0, np.pi / 2, 0.0]))
    centre = np.array([0.1, 0.05, 0.051])
    points = one_sided_cloud("master_chef_can", lying, centre)
    first, second = (global_poses(points, model, 1.0, EYE) for _ in range(2))
    assert first and len(first) == len(second)
    assert all(np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) for a, b in zip(first, second, strict=True))
    refined = _icp_batch([_Job(model, points[::10], r, t, 1.0) for r, t in first], FINE_ITERATIONS, library())
    best = min(refined, key=lambda fit: fit[3])
    assert np.linalg.norm(best[1] - centre) < 0.003
    assert rotation_error_deg(rotation_to_quaternion(best[0]), rotation_to_quaternion(lying), "master_chef_can") < 3.0


def test_a_half_hidden_can_gets_its_full_size_from_its_registration():
    """Issue 25: the registered model gives an occluded object's full size (``model_extent``), which the SG's
    size superlatives read (`PerceivedObject.size`) instead of the visible points' box."""
    from lpmtool.models.sg_features import object_arrays
    from lpmtool.perception.pose import Pose6Detector
    from lpmtool.world_model import PerceivedObject, WorldModel

    lying = _rz(0.3) @ _rodrigues(np.array([0.0, np.pi / 2, 0.0]))
    centre = np.array([0.1, 0.05, 0.051])
    points = one_sided_cloud("master_chef_can", lying, centre)
    axis = lying[:, 2]
    seen = points[(points - centre) @ axis < 0.01]  # the far end of the can hidden behind something
    box = oriented_box(seen)
    props = Pose6Detector()([box], [seen], [{"label": "master_chef_can"}])[0]
    full = np.sort(props["model_extent"])
    assert np.allclose(full, np.sort(library()["master_chef_can"].extent), atol=0.004)
    assert np.prod(box.extent) < 0.75 * np.prod(full)  # the visible box misses a good part of the can
    hidden = PerceivedObject("c1", {"obb": (box.center, box.extent, box.rotation), "model_extent": full})
    other = PerceivedObject("c2", {"obb": (centre, 0.9 * full, np.eye(3))})  # a box 0.9 the can's size each way
    sizes = object_arrays(WorldModel("s", [hidden, other], ["complete"]))["size"]
    assert sizes[0] > sizes[1]
    del hidden.properties["model_extent"]  # without the registration the hidden can would be the smaller one
    assert object_arrays(WorldModel("s", [hidden, other], ["complete"]))["size"][0] < sizes[1]
