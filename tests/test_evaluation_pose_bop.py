"""BOP's symmetry-aware pose errors (MSSD, MSPD) and their average recall, on known poses."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from lpmtool.evaluation.pose import (
    PoseErrors,
    average_recall,
    diameter_m,
    mspd_px,
    mssd_mm,
)
from lpmtool.perception.icp import _rodrigues
from lpmtool.perception.registration import _rz, rotation_to_quaternion
from lpmtool.perception.shape_models import library


def true_object(kind: str, rotation: np.ndarray, position=(0.1, 0.0, 0.05), scale: float = 1.0):
    model = library()[kind]
    return SimpleNamespace(kind=kind, label=model.label, position=np.asarray(position, float),
                           orientation=rotation_to_quaternion(rotation), extent=model.extent * scale)


def camera():
    k = np.array([[400.0, 0, 320], [0, 400.0, 240], [0, 0, 1]])
    ext = np.eye(4)
    ext[:3, :3] = np.array([[0.0, -1, 0], [-0.6, 0, -0.8], [0.8, 0, -0.6]])  # looking down at the table
    ext[:3, 3] = -ext[:3, :3] @ np.array([-0.6, 0.0, 0.8])
    return SimpleNamespace(intrinsics=k, extrinsics=ext, width=640)


def test_a_symmetric_pose_has_no_error_and_a_wrong_one_has():
    r = _rz(0.3)
    box, can = true_object("crackers_box", r), true_object("master_chef_can", r)
    cam = camera()
    q_half = rotation_to_quaternion(_rz(0.3 + np.pi))  # a box's half-turn about z: the same surface
    assert mssd_mm(box.position, q_half, box) < 1e-6
    assert mspd_px(box.position, q_half, box, cam) < 1e-6
    q_spun = rotation_to_quaternion(_rz(1.234))  # any turn about a can's axis (to the 2.5° discretisation)
    assert mssd_mm(can.position, q_spun, can) < 0.02 * diameter_m("master_chef_can") * 1000
    q_quarter = rotation_to_quaternion(_rz(0.3 + np.pi / 2))  # a quarter turn of a box is wrong
    assert mssd_mm(box.position, q_quarter, box) > 50
    assert mspd_px(box.position, q_quarter, box, cam) > 20


def test_mssd_of_a_pure_shift_is_the_shift_and_a_ball_ignores_its_rotation():
    r = _rodrigues(np.array([0.4, 0.1, -0.2]))
    cube = true_object("cube", r, scale=1.1)
    q = rotation_to_quaternion(r)
    assert abs(mssd_mm(cube.position + [0.003, 0.0, 0.004], q, cube) - 5.0) < 1e-6
    ball = true_object("ball", np.eye(3))
    tumbled = rotation_to_quaternion(_rodrigues(np.array([1.0, 2.0, 0.5])))
    assert abs(mssd_mm(ball.position + [0.0, 0.002, 0.0], tumbled, ball) - 2.0) < 1e-6


def test_average_recall_follows_the_bop_thresholds():
    cube = true_object("cube", np.eye(3))
    d_mm = diameter_m("cube") * 1000
    errors = PoseErrors()
    perfect = SimpleNamespace(get=lambda k: {"orientation": cube.orientation, "position": cube.position,
                                             "pose_model": "cube"}.get(k))
    errors.add(perfect, cube, camera())
    shifted = cube.position + [0.0, 0.0, 0.22 * d_mm / 1000]  # MSSD 22 % of the diameter: 6 of 10 thresholds
    errors.add(SimpleNamespace(get=lambda k: {"orientation": cube.orientation, "position": shifted,
                                              "pose_model": "cube"}.get(k)), cube, camera())
    errors.miss()
    bop = errors.summary()["bop"]
    assert bop["ar_mssd"] == round((1.0 + 0.6) / 2, 4)
    assert bop["ar_visible"] is not None and bop["ar_visible"] < bop["ar"]
    assert bop["n"] == 2 and bop["n_visible"] == 3
    assert average_recall([])["ar"] is None


def test_add_s_is_the_surface_distance_modulo_the_symmetries():
    from lpmtool.evaluation.pose import add_s_mm

    box = true_object("crackers_box", _rz(0.3))
    assert add_s_mm(box.position, rotation_to_quaternion(_rz(0.3 + np.pi)), box) < 1e-6  # not the sample spacing
    assert abs(add_s_mm(box.position + [0.002, 0.0, 0.0], box.orientation, box) - 2.0) < 1e-6
    assert add_s_mm(box.position, rotation_to_quaternion(_rz(0.3 + np.pi / 2)), box) > 20
