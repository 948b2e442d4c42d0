"""The label element's shape check (`pipeline.SHAPE_UNIT`, `recognition.override_shape`) runs where a label's value
matters and nowhere else, and every label a world model holds is the checked one: the shipped label network on
a corpus scene, each configuration against the complete world model of the same frame."""

from __future__ import annotations

import pytest

from lpmtool.observation_io import load_observation
from lpmtool.perception import Pipeline
from lpmtool.perception.recognition import shape_kinds

pytestmark = pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")

SHAPES = set(shape_kinds())


@pytest.fixture(scope="module")
def frame():
    observation = load_observation("scene09", "none", 0)[0]
    pipeline = Pipeline()
    complete = pipeline.perceive(observation, "complete")
    return pipeline, observation, {o.id: o for o in complete.objects}


def _checked(world_model) -> int:
    return sum(n for unit, n, _ in world_model.unit_calls if unit == "shape")


def _labels(world_model) -> dict:
    return {o.id: (o.get("label"), o.get("label_scores")) for o in world_model.objects if o.has("label")}


@pytest.mark.parametrize("configuration", [
    ["pd:3dof|cd:red", "pd:6dof|ld:chips_can"],     # a YCB label on every candidate
    ["pd:6dof|cd:green", "pd:3dof|ld:bleach_cleanser"],
    ["ld:gear"],                                     # a shape on every candidate
    ["ld:cube|cd:green", "pd:3dof|cd:green", "pd:6dof|gd:cylinder"],  # the geometry reads every label
])
def test_every_label_a_world_model_holds_is_the_checked_one(frame, configuration):
    pipeline, observation, complete = frame
    wm = pipeline.perceive(observation, configuration, defer_6dof=True)
    assert wm.objects
    for oid, got in _labels(wm).items():
        assert got == (complete[oid].get("label"), complete[oid].get("label_scores")), oid
    for oid, o in complete.items():  # and the positives are those of the checked labels
        for s in configuration:
            if s == "ld:gear":
                assert (oid in {x.id for x in wm.objects}) == (o.get("label") == "gear")


def test_a_query_for_a_ycb_label_checks_only_the_shapes_it_keeps(frame):
    pipeline, observation, complete = frame
    wm = pipeline.perceive(observation, ["pd:3dof|ld:chips_can"], defer_6dof=True)
    shapes = [o for o in complete.values() if o.get("label") in SHAPES]
    assert len(shapes) >= 5 and _checked(wm) == 0  # no shape kept, none checked
    assert [o.get("label") for o in wm.objects] == ["chips_can"]
    red = pipeline.perceive(observation, ["pd:3dof|ld:chips_can", "cd:red"], defer_6dof=True)
    kept_shapes = [o for o in red.objects if o.get("label") in SHAPES]
    assert _checked(red) == len(kept_shapes) < len(shapes)
    # a query for a shape checks every shape label
    assert _checked(pipeline.perceive(observation, ["ld:gear"])) == len(shapes)


def test_a_session_checks_a_remembered_label_when_a_shape_is_asked(frame):
    _, observation, complete = frame
    session = Pipeline(remember=True)
    session.perceive(observation, ["ld:chips_can"])  # every label computed, no shape checked
    gears = session.perceive(observation, ["ld:gear"])
    assert gears.timings.get("session_reused") == 1.0
    assert sorted(o.id for o in gears.objects) == sorted(k for k, o in complete.items() if o.get("label") == "gear")
    assert _checked(gears) == sum(o.get("label") in SHAPES for o in complete.values())


def test_no_unit_runs_twice_on_a_candidate(frame):
    pipeline, observation, _ = frame
    # the geometry needs every label (phase 1); ld:cube|cd:green asks again for the green ones (phase 2)
    wm = pipeline.perceive(observation, ["ld:cube|cd:green", "pd:6dof|gd:cylinder"], defer_6dof=True)
    for unit in ("label", "shape"):
        assert sum(n for u, n, _ in wm.unit_calls if u == unit) <= wm.candidates
    assert sum(n for u, n, _ in wm.unit_calls if u == "label") == wm.candidates


def test_the_checks_a_configuration_needs_run_in_one_batch(frame):
    pipeline, observation, complete = frame
    # ld:cube on the green ones waits for the check; the yellow ones are kept (pd:3dof|cd:yellow) with the
    # label ld:sugar_packet computed for them: one batch for both, at the world model's assembly
    config = ["rd:right", "ld:sugar_packet|cd:yellow", "ld:cube|cd:green", "pd:3dof|cd:yellow", "pd:6dof|cd:green"]
    wm = pipeline.perceive(observation, config, defer_6dof=True)
    assert [u for u, n, _ in wm.unit_calls if n and u in ("label", "shape")] == ["label", "shape"]
    for oid, got in _labels(wm).items():
        assert got == (complete[oid].get("label"), complete[oid].get("label_scores")), oid
