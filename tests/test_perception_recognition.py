"""Model fitting as evidence for the label and the geometry (`lpmtool.perception.recognition`), and a lying cup
recognised and posed within the issue's targets."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from lpmtool.perception.recognition import UNEXPLAINED, geometry_from_label, kind_of_label, weigh_labels


def fit(residual: float):
    return SimpleNamespace(residual=residual)


def test_the_registration_residuals_weigh_the_labels():
    scores = {"cube": 0.5, "cup": 0.45, "other": 0.05}
    label, weighed = weigh_labels(scores, {"cube": fit(0.0016), "cup": fit(0.0003)})
    assert label == "cup" and weighed["cup"] > 0.9 * (0.5 + 0.45) and weighed["other"] == 0.05
    assert weigh_labels(scores, {"cube": fit(0.0003), "cup": fit(0.0016)})[0] == "cube"
    # no model explains the points: `other`, with the network's own (low) probability of it
    label, weighed = weigh_labels(scores, {"cube": fit(UNEXPLAINED + 0.001), "cup": fit(UNEXPLAINED + 0.002)})
    assert label == "other" and weighed == scores
    assert weigh_labels(scores, {}) == ("cube", scores)


def test_a_recognised_kind_gives_its_geometry_class():
    lying_bottle = {"geometry": "cuboid", "geometry_scores": {"sphere": 0.0, "cylinder": 0.4, "cuboid": 0.6}}
    confident = {"label": "mustard_sauce_bottle", "label_scores": {"mustard_sauce_bottle": 0.97}, "label_fit": None}
    assert geometry_from_label(lying_bottle, confident)["geometry"] == "cylinder"
    explained = {"label": "mustard_sauce_bottle", "label_scores": {"mustard_sauce_bottle": 0.6}, "label_fit": 0.0008}
    assert geometry_from_label(lying_bottle, explained)["geometry"] == "cylinder"
    unsure = {"label": "mustard_sauce_bottle", "label_scores": {"mustard_sauce_bottle": 0.6}, "label_fit": 0.0025}
    assert geometry_from_label(lying_bottle, unsure) == lying_bottle
    other = {"label": "other", "label_scores": {"other": 0.99}, "label_fit": None}
    assert geometry_from_label(lying_bottle, other) == lying_bottle
    assert kind_of_label("cup") == "cup" and kind_of_label("chips_can") == "chips_can" and kind_of_label("other") is None


@pytest.mark.parametrize("yaw", [2.5])
def test_a_lying_cup_is_labelled_a_cup_and_posed_within_the_targets(yaw):
    from scipy.spatial.transform import Rotation

    from lpmtool.evaluation.matching import match_objects
    from lpmtool.evaluation.pose import quaternion_matrix, rotation_error_deg
    from lpmtool.perception import Pipeline
    from lpmtool.world.render import render
    from lpmtool.world.spec import ObjectSpec, SceneSpec

    lying = tuple((Rotation.from_euler("z", yaw) * Rotation.from_euler("x", math.pi / 2)).as_quat())
    spec = SceneSpec(id="lying-cup", table_size=(0.8, 1.0), seed=0, description="a cup on its side and a cube",
                     objects=(ObjectSpec("o1", "cup", "red", 0.05, 0.1, 0.0, 1.0, z=0.036, orientation=lying),
                              ObjectSpec("o2", "cube", "yellow", 0.1, -0.2, 0.3, 1.0)))
    obs, truth = render(spec)
    wm = Pipeline().perceive(obs, "complete")
    cup = next(o for o in wm.objects if match_objects(wm, truth).get(o.id) == "o1")
    t = truth.object("o1")
    assert abs(quaternion_matrix(t.orientation)[2, 2]) < 0.2  # the settled cup still lies: its axis is level
    assert cup.get("label") == "cup" and cup.get("geometry") == "cylinder" and cup.get("pose_model") == "cup"
    assert np.linalg.norm(np.asarray(cup.get("position")) - t.position) < 0.005
    assert rotation_error_deg(cup.get("orientation"), t.orientation, "cup") < 5.0


def test_a_lying_cup_the_network_is_sure_is_a_cube_is_labelled_cup_by_its_model():
    """`override_shape`: a confident shape label whose model fits poorly gives way to a shape that fits clearly
    better (the network's two probabilities swapped); a right one keeps its label and its scores."""
    from lpmtool.perception.icp import _rodrigues
    from lpmtool.perception.recognition import recognise
    from lpmtool.perception.registration import _rz
    from tests.test_perception_registration import one_sided_cloud

    cup = one_sided_cloud("cup", _rz(0.5) @ _rodrigues(np.array([np.pi / 2, 0.0, 0.0])), (0.0, 0.0, 0.035))
    cube = one_sided_cloud("cube", _rz(0.3), (0.1, 0.1, 0.025), 1.0, seed=3)
    sure = {"cube": 0.999, "cup": 0.0005, "ball": 0.0005}
    out = recognise([{"label": "cube", "label_scores": dict(sure)}] * 2, [cup, cube])
    assert out[0]["label"] == "cup" and out[0]["label_scores"]["cup"] == 0.999
    assert out[0]["label_scores"]["cube"] == 0.0005 and out[0]["label_fit"] < 0.002  # explained (no restarts here)
    assert out[1]["label"] == "cube" and out[1]["label_scores"] == sure
    assert out[1]["label_fits"]["cube"].residual == out[1]["label_fit"]


def test_a_partly_seen_candidate_keeps_the_networks_shape_label():
    """A candidate half hidden behind a nearer object, or cut by the image's border, is only part of its object:
    `override_shape` does not weigh its own model's fit against the network there (a green cube hidden behind a
    can, its visible face explained better by a gear on its edge, was called a gear)."""
    from lpmtool.perception.icp import _rodrigues
    from lpmtool.perception.occlusion import partly_seen
    from lpmtool.perception.recognition import recognise
    from lpmtool.perception.registration import _rz
    from tests.test_perception_registration import one_sided_cloud

    cup = one_sided_cloud("cup", _rz(0.5) @ _rodrigues(np.array([np.pi / 2, 0.0, 0.0])), (0.0, 0.0, 0.035))
    sure = {"cube": 0.999, "cup": 0.0005, "ball": 0.0005}
    out = recognise([{"label": "cube", "label_scores": dict(sure)}], [cup], partly_seen=lambda i: True)
    assert out[0]["label"] == "cube" and out[0]["label_scores"] == sure

    depth = np.full((40, 60), 1.0)
    block = np.arange(40 * 60).reshape(40, 60)[10:30, 20:36].ravel()  # a 20 x 16 candidate at 1 m
    assert not partly_seen(block, depth)  # the table around it is as far: seen whole
    depth[:, 36:44] = 0.8  # an object 20 cm nearer stands against its right side
    assert partly_seen(block, depth)
    left = np.arange(40 * 60).reshape(40, 60)[0:30, 0:20].ravel()  # cut by the image's left and top borders
    assert partly_seen(left, np.full((40, 60), 1.0))
