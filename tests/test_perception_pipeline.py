"""The pipeline's execution semantics: conditional execution, shared work, Υ* vs Υ, timings, isolation."""

from __future__ import annotations

import inspect
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _perception_synth import BLUE, GREEN, RED, YELLOW, Prim, SynthScene, render

from lpmtool.errors import BadInput
from lpmtool.observation import Observation
from lpmtool.perception import Pipeline
from lpmtool.perception.label import CLASSES, LabelClassifier
from lpmtool.perception.recognition import kind_of_label
from lpmtool.symbols import perceptual_space
from lpmtool.world_model import PerceivedObject

pytestmark = pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")

SCENE = SynthScene(prims=[
    Prim("sphere", (0.05, 0.45), (0.045,), RED),
    Prim("cylinder", (0.1, 0.0), (0.04, 0.12), BLUE),
    Prim("box", (0.0, -0.4), (0.08, 0.12, 0.1), GREEN, yaw=0.4),
    Prim("box", (0.25, 0.2), (0.06, 0.06, 0.06), RED),
    Prim("sphere", (-0.15, -0.1), (0.035,), YELLOW),
])


@pytest.fixture(scope="module")
def observation() -> Observation:
    return render(SCENE)[0]


@pytest.fixture(scope="module")
def label_model() -> LabelClassifier:
    rng = np.random.default_rng(0)
    x = rng.integers(0, 255, size=(27, 32, 32, 3), dtype=np.uint8)
    return LabelClassifier(hidden_layer_sizes=(8,), max_iter=20).fit(
        x, [CLASSES[i % len(CLASSES)] for i in range(27)], augment=False)


def _plain(value):
    """A property as plain JSON data (what the world model serialises)."""
    return PerceivedObject("x", {"v": value}).to_dict()["properties"]["v"]


class Counting:
    """Wraps a detector and records how many candidates each call labelled."""

    def __init__(self, inner):
        self.inner = inner
        self.calls: list[int] = []

    def __call__(self, *args, **kwargs):
        batch = args[-1] if not isinstance(args[-1], tuple) else args[0]
        self.calls.append(len(batch))
        return self.inner(*args, **kwargs)


def _counting_pipeline(label_model) -> Pipeline:
    p = Pipeline(label_model=label_model)
    p.geometry = Counting(p.geometry)
    p.pose6 = Counting(p.pose6)
    p.color = Counting(p.color)
    return p


def test_conditional_runs_the_element_only_on_the_conditions_positives(observation, label_model):
    p = _counting_pipeline(label_model)
    wm = p.perceive(observation, ["gd:sphere|cd:red"])
    assert p.color.calls == [5]  # the condition runs on every candidate, once
    assert p.geometry.calls == [2]  # only the two red candidates
    assert [o.get("geometry") for o in wm.objects] == ["sphere"]
    assert wm.objects[0].get("color") == "red"
    assert wm.candidates == 5


def test_shared_work_is_done_once(observation, label_model):
    p = _counting_pipeline(label_model)
    wm = p.perceive(observation, ["pd:6dof|gd:sphere", "gd:cuboid", "pd:6dof|gd:cuboid", "gd:sphere|cd:red",
                                  "cd:blue", "cd:red"])
    assert p.color.calls == [5]
    assert p.geometry.calls == [5]  # once per candidate although four symbols need geometry
    assert sum(p.pose6.calls) == 4  # spheres and cuboids, each once
    kept = {o.get("geometry") for o in wm.objects}
    assert kept == {"sphere", "cuboid", "cylinder"}  # the blue cylinder is kept by cd:blue


def test_adaptive_single_referent_keeps_only_the_positives(observation, label_model):
    wm = Pipeline(label_model=label_model).perceive(observation, ["pd:6dof|gd:sphere"])
    assert len(wm.objects) == 2
    for o in wm.objects:
        # model_extent: the registered model's full box, reported only where its fit is within 1 mm
        assert set(o.properties) - {"model_extent"} == {"geometry", "geometry_scores", "position", "orientation",
                                                        "pose_model"}
        assert o.provenance["position"] == "pd:6dof|gd:sphere"
    # pd:6dof's model choice reads the label, timed as the label unit; points and oriented boxes are each
    # prepared once and timed on their own (what `lpmtool.experiments.bounds` costs a configuration from)
    assert set(wm.timings) == {"total_s", "segmentation_s", "geometry_s", "label_s", "points_s", "obb_s",
                               "pose_s"}
    assert wm.timings["total_s"] >= sum(v for k, v in wm.timings.items() if k != "total_s")
    assert wm.timings["segmentation_s"] > 0
    # every batch is logged with its candidates (the samples the bounds' cost model is fitted on): the geometry
    # on the five, with the label it takes a recognised kind's class from (`recognition`), then oriented boxes
    # and registration on the two spheres alone (pd:6dof's label is the one already computed); two candidates'
    # points were prepared, and timed, by segmentation's fragment-join test (perception/occlusion.py)
    assert [(u, n) for u, n, _ in wm.unit_calls] == [("prep:points", 3), ("label", 5), ("geometry", 5),
                                                     ("prep:obb", 2), ("pose6", 2)]
    logged = dict(zip(("points_s", "label_s", "geometry_s", "obb_s", "pose_s"),
                      (s for _, _, s in wm.unit_calls), strict=True))
    assert logged == pytest.approx({k: wm.timings[k] for k in logged})


def test_box_and_region_elements_describe_but_do_not_select(observation, label_model):
    p = Pipeline(label_model=label_model)
    # "the biggest red object": boxes run on every candidate, Υ* holds the red objects with their boxes
    wm = p.perceive(observation, ["bd:non_oriented", "pd:6dof|cd:red"])
    assert sorted(o.get("color") for o in wm.objects) == ["red", "red"]
    assert all(o.get("aabb") is not None and o.provenance["aabb"] == "bd:non_oriented" for o in wm.objects)
    assert wm.timings["bbox_s"] > 0
    # "the ball on the left": the spheres, each with its region
    wm = p.perceive(observation, ["rd:left", "pd:6dof|gd:sphere"])
    assert sorted(o.get("geometry") for o in wm.objects) == ["sphere", "sphere"]
    assert {o.get("region") for o in wm.objects} <= {"left", "center", "right"}
    # alone they select: a region its positives, a box every candidate
    alone = p.perceive(observation, ["rd:left"]).objects
    assert alone and all(o.get("region") == "left" for o in alone)
    assert len(p.perceive(observation, ["bd:non_oriented"]).objects) == 5


def test_complete_is_every_candidate_with_every_property(observation, label_model):
    wm = Pipeline(label_model=label_model).perceive(observation, "complete")
    assert len(wm.objects) == wm.candidates == 5
    for o in wm.objects:
        assert {"color", "geometry", "label", "region", "position", "orientation", "aabb", "obb"} <= set(o.properties)
    assert {"color_s", "geometry_s", "label_s", "bbox_s", "region_s", "pose_s"} <= set(wm.timings)
    assert wm.configuration == ["complete"]


def test_complete_equals_the_union_of_all_configurations(observation, label_model):
    p = Pipeline(label_model=label_model)
    complete = {o.id: o.properties for o in p.perceive(observation, "complete").objects}
    seen: dict[str, set[str]] = {cid: set() for cid in complete}
    # alone, a symbol keeps only its positives (a label of "other" is nobody's positive); beside pd:3dof,
    # which selects everywhere, every property it computed is visible
    configurations = [[sym] for sym in perceptual_space()] + [[sym, "pd:3dof"] for sym in perceptual_space()]
    for config in configurations:
        sym = config[0]
        for o in p.perceive(observation, config).objects:
            for k, v in o.properties.items():
                if k == "position" and "orientation" not in o.properties:
                    continue  # pd:3dof's centroid; complete reports the 6-DOF box centre
                assert _plain(v) == _plain(complete[o.id][k]), (sym.name, o.id, k)
                seen[o.id].add(k)
    for cid, props in complete.items():
        assert seen[cid] == set(props), cid


def test_a_comma_separated_configuration_names_its_symbols(observation, label_model):
    wm = Pipeline(label_model=label_model).perceive(observation, "cd:red,pd:6dof|gd:sphere")
    assert wm.configuration == ["cd:red", "pd:6dof|gd:sphere"]
    assert {o.get("color") for o in wm.objects if o.get("geometry") != "sphere"} == {"red"}


def test_unknown_or_empty_configurations_are_bad_input(observation, label_model):
    p = Pipeline(label_model=label_model)
    with pytest.raises(BadInput, match="did you mean"):
        p.perceive(observation, ["gd:spehre"])
    with pytest.raises(BadInput, match="outside the five families"):
        p.perceive(observation, ["rd:left|cd:red"])
    with pytest.raises(BadInput):
        p.perceive(observation, [])


def test_same_observation_same_world_model(observation, label_model):
    p = Pipeline(label_model=label_model)
    a, b = p.perceive(observation, "complete"), p.perceive(observation, "complete")
    assert [o.to_dict() for o in a.objects] == [o.to_dict() for o in b.objects]


def test_the_pipeline_cannot_reach_ground_truth():
    # its only input is an Observation: pixels, depth and camera (and a keyword-only switch: when pd:6dof runs)
    sig = inspect.signature(Pipeline.perceive)
    assert list(sig.parameters) == ["self", "observation", "configuration", "defer_6dof"]
    assert sig.parameters["defer_6dof"].kind is inspect.Parameter.KEYWORD_ONLY
    assert sig.parameters["defer_6dof"].default is False
    assert set(Observation.__dataclass_fields__) == {"scene_id", "rgb", "depth", "camera"}
    # no perception module imports the world (where ground truth lives) nor the simulator, nor the TUI's Textual
    code = ("import sys; import lpmtool.perception, lpmtool.perception.pipeline; "
            "print(any(m == 'pybullet' or m == 'lpmtool.world' or m.startswith('lpmtool.world.') or m.startswith('lpmtool.evaluation') "
            "or m == 'textual' or m.startswith('textual.') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
    root = Path(__file__).resolve().parents[1] / "lpmtool" / "perception"
    for path in root.glob("*.py"):
        text = path.read_text().lower()
        for word in ("pybullet", "getcameraimage", "segmentation_mask", "seg_mask", "ground_truth",
                     "instance_mask"):
            assert word not in text, (path.name, word)


def test_colours_for_a_question_are_perceived_for_the_named_objects_alone(observation, label_model):
    """`with_colors` (the grounder's clarifying question on an adaptive world model without colours): the
    named objects get the colour complete perception gives them, marked as the question's; nothing else
    changes, and the world model it started from is left as it was."""
    p = _counting_pipeline(label_model)
    complete = {o.id: o.get("color") for o in p.perceive(observation, "complete").objects}
    lean = p.perceive(observation, ["gd:sphere"])
    assert lean.objects and not any(o.has("color") for o in lean.objects)
    named = [lean.objects[0].id]
    p.color.calls.clear()
    richer = p.with_colors(observation, lean, named)
    assert p.color.calls == [1]  # one candidate's pixels classified, no other
    assert [o.id for o in richer.objects] == [o.id for o in lean.objects]
    for o in richer.objects:
        assert o.get("color") == (complete[o.id] if o.id in named else None)
        assert o.provenance.get("color") == ("clarification" if o.id in named else None)
    assert not any(o.has("color") for o in lean.objects)
    assert richer.timings["clarification_s"] > 0 and richer.timings["total_s"] == lean.timings["total_s"]
    assert p.with_colors(observation, richer, named) is richer  # nothing missing: nothing to do


def test_deferred_6dof_poses_only_the_objects_asked_for_after_the_fact(observation, label_model):
    p = Pipeline(label_model=label_model)
    config = ["pd:6dof|cd:red", "cd:blue"]
    full = {o.id: o for o in p.perceive(observation, config).objects}
    wm = p.perceive(observation, config, defer_6dof=True)
    # the same objects; the red ones carry pd:3dof's position (provenance: the symbol that asked) and no pose yet
    assert [o.id for o in wm.objects] == list(full)
    red = [o.id for o in wm.objects if o.get("color") == "red"]
    assert len(red) == 2 and all(not wm.object(i).has("orientation") and wm.object(i).has("position") for i in red)
    assert wm.object(red[0]).provenance["position"] == "pd:6dof|cd:red"
    assert [u for u, _, _ in wm.unit_calls] == ["color", "prep:points", "prep:extent", "pose3"]  # no registration
    blue = next(o.id for o in wm.objects if o.get("color") == "blue")
    # the constraints name one red object and the blue one: only the red one is registered (blue never asked)
    posed = p.pose_objects(wm, [red[1], blue])
    assert posed.object(red[1]).get("orientation") is not None and not posed.object(red[0]).has("orientation")
    assert not posed.object(blue).has("orientation")
    for key in ("position", "orientation", "pose_model"):  # registered alone: the pose of the whole run
        assert np.array_equal(np.asarray(posed.object(red[1]).get(key)), np.asarray(full[red[1]].get(key)))
    # the label its model is chosen by, and the geometry only when that label names no catalogue kind
    label = p.perceive(observation, "complete").object(red[1]).get("label")  # (what pd:6dof read, not kept here)
    named = kind_of_label(label) is not None
    assert [(u, n) for u, n, _ in posed.unit_calls[4:]] == [("label", 1), *([] if named else [("geometry", 1)]),
                                                            ("prep:obb", 1), ("pose6", 1)]
    t = posed.timings
    assert t["total_s"] == pytest.approx(wm.timings["total_s"] + t["deferred_pose_s"])
    assert t["pose_s"] > wm.timings["pose_s"] and "label_s" in t and "label_s" not in wm.timings
    assert p.pose_objects(posed, [red[1]]) is posed  # nothing left to pose
    # complete perception poses every candidate whatever the flag
    assert all(o.has("orientation") for o in p.perceive(observation, "complete", defer_6dof=True).objects)


def test_a_session_reuses_its_observation_and_drops_it_when_the_frame_changes(observation, label_model):
    fresh = Pipeline(label_model=label_model)
    session = Pipeline(label_model=label_model, remember=True)
    first = session.perceive(observation, ["pd:6dof|cd:red"])
    assert "session_reused" not in first.timings and first.timings["segmentation_s"] > 0
    # the next instruction on the same observation: no segmentation, colour not recomputed, only what is new
    second = session.perceive(observation, ["gd:sphere", "pd:6dof|cd:red"])
    assert second.timings["session_reused"] == 1.0 and second.timings["segmentation_s"] == 0.0
    # (the two red ones have their points, and the label pd:6dof chose their model by, from the first: a label
    # that names a kind chooses it alone, so no geometry ran for them; one more candidate's points were prepared
    # by segmentation's fragment-join test, perception/occlusion.py)
    assert [(u, n) for u, n, _ in second.unit_calls] == [("prep:points", 2), ("label", 3), ("geometry", 5)]
    # ... and the world model is the one a fresh run gives: nothing computed for the first leaks in
    for wm, config in ((second, ["gd:sphere", "pd:6dof|cd:red"]), (session.perceive(observation, ["cd:blue"]),
                                                                     ["cd:blue"])):
        want = fresh.perceive(observation, config)
        assert [o.to_dict() for o in wm.objects] == [o.to_dict() for o in want.objects]
    # a different frame under the same scene id: new candidates, nothing reused
    other = render(SynthScene(prims=SCENE.prims[:2]))[0]
    assert other.scene_id == observation.scene_id
    wm = session.perceive(other, ["cd:blue"])
    assert "session_reused" not in wm.timings and wm.candidates == 2
    assert "session_reused" not in session.perceive(observation, ["cd:blue"]).timings  # (dropped)
    assert Pipeline().remember is False  # the default: what the experiments' timed runs use


def test_the_experiments_never_reuse_work():
    from lpmtool.experiments.toolkit import RealToolkit
    from lpmtool.grounder import Grounder

    assert RealToolkit().pipeline.remember is False
    assert Grounder.of(None, None).pipeline.remember is False
