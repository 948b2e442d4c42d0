"""The simulated arm: pick and place succeed on a tiny scene, a failed grasp is reported (not raised), planning
and the run never need the ground truth, and no motion happens without a grounded constraint."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from lpmtool import world
from lpmtool.evaluation.matching import match_objects
from lpmtool.execute import PlanError, execute_constraints, plan
from lpmtool.execute.run import execute
from lpmtool.perception import Pipeline
from lpmtool.world.spec import parse_spec

TINY = {"id": "tiny-execute", "table": {"size": [0.7, 1.0]}, "objects": [
    {"id": "o1", "kind": "cube", "color": "red", "position": [0.0, 0.15], "yaw": 0.3},
    {"id": "o2", "kind": "crackers_box", "position": [0.05, -0.15], "yaw": 0.2},
    {"id": "o3", "kind": "cup", "color": "blue", "position": [-0.15, 0.0]},
]}
CONFIG = ["gd:cuboid", "gd:cylinder", "bd:oriented", "pd:6dof"]  # no label network needed


@pytest.fixture(scope="module")
def tiny():
    spec = parse_spec(TINY, "tiny")
    obs, truth = world.render(spec)
    wm = Pipeline().perceive(obs, CONFIG)
    ids = {t: c for c, t in match_objects(wm, truth).items()}
    return spec, wm, ids


def test_pick_lifts_the_referent_and_only_it(tiny):
    spec, wm, ids = tiny
    out = execute_constraints(spec, wm, [f"constraint:pick({ids['o1']})"], {c: t for t, c in ids.items()})
    assert out["success"], out["checks"]
    assert out["checks"][0]["reason"].startswith("o1 ")
    assert {"planning_s", "simulation_s"} <= set(out["timings"])


@pytest.mark.parametrize("relation", ["near", "on"])
def test_place_puts_the_referent_near_or_on_the_landmark(tiny, relation):
    spec, wm, ids = tiny
    constraint = f"constraint:place({ids['o1']},{relation},{ids['o2']})"
    out = execute_constraints(spec, wm, [constraint], {c: t for t, c in ids.items()})
    assert out["success"], out["checks"]


def test_a_failed_grasp_is_reported_not_raised(tiny):
    spec, wm, ids = tiny
    fooled = Pipeline().perceive(world.render(spec)[0], CONFIG)
    cube = fooled.object(ids["o1"])
    # perception got the cube 20 cm off, on empty table: the suction cup finds nothing there
    cube.properties["position"] = np.asarray(cube.get("position")) + [0.2, 0.1, 0.0]
    cube.properties.pop("obb")
    out = execute_constraints(spec, fooled, [f"constraint:pick({ids['o1']})"], {c: t for t, c in ids.items()})
    assert out["success"] is False
    failed = [c for c in out["checks"] if not c["ok"]]
    assert failed and failed[0]["kind"] == "grasp" and "grasp failed" in failed[0]["reason"]


def test_planning_and_the_run_never_read_the_ground_truth(tiny, monkeypatch):
    spec, wm, ids = tiny

    def forbidden(*_a, **_k):
        raise AssertionError("the ground truth was read while planning or acting")

    import lpmtool.evaluation.matching as matching
    import lpmtool.world.cache as cache

    monkeypatch.setattr(world, "get_ground_truth", forbidden)
    monkeypatch.setattr(cache, "cached_ground_truth", forbidden)
    monkeypatch.setattr(matching, "match_objects", forbidden)
    constraints = [f"constraint:place({ids['o1']},near,{ids['o3']})"]
    steps = plan(wm, constraints)
    assert [s.action for s in steps] == ["pick", "place"]
    out = execute_constraints(spec, wm, constraints, true_ids=None)
    assert "checks" not in out and all(o["ok"] for o in out["outcomes"])


def test_plan_errors_name_the_reason(tiny):
    _, wm, ids = tiny
    with pytest.raises(PlanError, match="not in the world model"):
        plan(wm, ["constraint:pick(c99)"])
    with pytest.raises(PlanError, match="not a planning constraint"):
        plan(wm, ["object:o1"])


def test_no_motion_without_a_grounded_constraint(tiny):
    spec, wm, _ = tiny
    grounder = SimpleNamespace(ground=lambda scene, text, complete=False: SimpleNamespace(
        text=text, mode="adaptive", status="ambiguous", perceptual_symbols=[], constraints=[], true_ids={},
        message=None, clarification="which cube: the red one or the blue one?", timings={}, world_model=wm))
    out = execute(grounder, "scene01", "pick up the cube")
    assert out["success"] is False and out["timings"]["simulation_s"] == 0.0
    assert "does not move" in out["checks"][0]["reason"] and "which cube" in out["checks"][0]["reason"]


def test_execute_rejects_an_unknown_scene_or_bad_text_with_exit_2(capsys):
    from lpmtool.cli import main

    assert main(["execute", "scene99", "pick up the cube"]) == 2
    assert "unknown scene" in capsys.readouterr().err
    assert main(["execute", "scene01", "pick up the flurble"]) == 2
    assert "flurble" in capsys.readouterr().err
