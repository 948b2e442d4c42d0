"""BOP's MSSD / MSPD and their average recall (`lpmtool.evaluation.bop`)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from _perception_synth import SynthScene, render

from lpmtool.evaluation.bop import MSPD_THRESHOLDS_PX, MSSD_THRESHOLDS, BopRecall, pose_errors
from lpmtool.perception.shape_models import library


@pytest.fixture(scope="module")
def camera():
    return render(SynthScene(width=64, height=48))[0].camera


def _true(kind: str, q=(0.0, 0.0, 0.0, 1.0), position=(0.1, 0.0, 0.05)):
    return SimpleNamespace(kind=kind, extent=tuple(library()[kind].extent), orientation=q, position=position)


def _about_z(deg: float):
    h = math.radians(deg) / 2
    return (0.0, 0.0, math.sin(h), math.cos(h))


def test_the_true_pose_has_no_error_and_full_recall(camera):
    t = _true("crackers_box")
    mssd, mspd, diameter = pose_errors(t.position, t.orientation, t, camera)
    assert mssd == pytest.approx(0, abs=1e-9) and mspd == pytest.approx(0, abs=1e-6) and diameter > 0.2
    bop = BopRecall()
    bop.add(t.position, t.orientation, t, camera)
    assert bop.summary()["ar"] == 1.0


def test_symmetries_are_not_errors_but_a_quarter_turn_of_a_box_is(camera):
    cup = _true("cup")
    assert pose_errors(cup.position, _about_z(37), cup, camera)[0] < 0.002  # a cup about its axis (5° steps)
    box = _true("crackers_box")
    assert pose_errors(box.position, _about_z(180), box, camera)[0] == pytest.approx(0, abs=1e-6)
    mssd, _, diameter = pose_errors(box.position, _about_z(90), box, camera)
    assert mssd > MSSD_THRESHOLDS[-1] * diameter  # wrong at every threshold


def test_a_missed_object_counts_as_wrong_and_recall_falls_with_the_error(camera):
    t = _true("cube")
    bop = BopRecall()
    bop.add(t.position, t.orientation, t, camera)
    bop.add_missing()
    assert bop.summary() == {"ar": 0.5, "ar_mssd": 0.5, "ar_mspd": 0.5, "n": 2, "estimated": 1}
    shifted = BopRecall()
    diameter = pose_errors(t.position, t.orientation, t, camera)[2]
    # a shift of 0.22 diameters passes 6 of the 10 MSSD thresholds (0.25 .. 0.50)
    shifted.add(np.add(t.position, (0.0, 0.22 * diameter, 0.0)), t.orientation, t, camera)
    assert shifted.summary()["ar_mssd"] == pytest.approx(0.6)
    assert len(MSPD_THRESHOLDS_PX) == 10
