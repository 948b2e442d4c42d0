"""The simulated arm: pick and place succeed on a tiny scene, a failed grasp is reported (not raised), planning
and the run never need the ground truth, and no motion happens without a grounded constraint."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from lpmtool import world
from lpmtool.errors import BadInput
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
    from lpmtool.grounder import Observations

    grounder = SimpleNamespace(observations=Observations(), ground=lambda source, text, **_: SimpleNamespace(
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


# -- the planner on hand-made world models (no simulator) ---------------------------------------------------------
def _wm(*objects):
    from lpmtool.world_model import PerceivedObject, WorldModel

    return WorldModel("hand-made", [PerceivedObject(i, dict(p)) for i, p in objects], ["pd:3dof"])


def test_a_position_only_object_takes_its_size_from_its_model():
    from lpmtool.execute.plan import footprint

    # pd:3dof + ld: a master chef can (10.2 cm across, 13.9 cm tall) whose centre perception put at 7 cm
    can = footprint(_wm(("c1", {"position": [0.0, 0.0, 0.0695], "label": "master_chef_can"})), "c1")
    assert can.source == "model" and can.round
    assert can.half_long == pytest.approx(0.051, abs=0.003) and can.top == pytest.approx(0.139, abs=0.003)
    # pd:6dof registered a lying sugar packet (its model 17.5 cm long along y): turned by 90 degrees, its long
    # side lies along x
    from scipy.spatial.transform import Rotation

    def packet(yaw_deg):
        q = Rotation.from_euler("z", yaw_deg, degrees=True).as_quat()
        wm = _wm(("c2", {"position": [0.1, 0.1, 0.019], "orientation": q, "pose_model": "sugar_packet"}))
        return footprint(wm, "c2")

    turned, straight = packet(90), packet(0)
    assert turned.source == "model" and not turned.round
    assert turned.half_long == pytest.approx(0.0875, abs=0.002) and turned.half_short == pytest.approx(0.0445,
                                                                                                        abs=0.002)
    assert turned.half_size[0] > 1.5 * turned.half_size[1] and straight.half_size[1] > 1.5 * straight.half_size[0]
    # nothing but a position: a guess, said so
    assert footprint(_wm(("c3", {"position": [0.0, 0.2, 0.02]})), "c3").source == "guess"


def test_near_release_points_keep_clear_of_every_perceived_object():
    from lpmtool.execute.plan import CLEAR, footprint

    cube = {"position": [-0.2, 0.0, 0.025], "label": "cube"}
    wm = _wm(("c1", cube), ("c2", {"position": [0.0, 0.0, 0.0695], "label": "master_chef_can"}),
             ("c3", {"position": [-0.1, 0.0, 0.0695], "label": "master_chef_can"}),  # on the cube's own side
             ("c4", {"position": [0.0, -0.12, 0.0695], "label": "master_chef_can"}))
    place = plan(wm, ["constraint:place(c1,near,c2)"])[1]
    held = footprint(wm, "c1")
    for point in [place.target] + [p for p, _ in place.alternatives[:5]]:
        spot = held.outline(point)
        assert spot.clearance(footprint(wm, "c2").outline()) < 0.10  # near the landmark
    spot = held.outline(place.target)
    for other in ("c3", "c4"):
        assert spot.clearance(footprint(wm, other).outline()) >= CLEAR - 1e-3
    assert place.held_radius > 0


def test_an_object_that_cannot_go_into_the_cup_is_said_so():
    wm = _wm(("c1", {"obb": [np.array([0.0, 0.2, 0.04]), np.array([0.08, 0.08, 0.08]), np.eye(3)]}),
             ("c2", {"obb": [np.array([0.0, -0.1, 0.04]), np.array([0.07, 0.07, 0.08]), np.eye(3)],
                     "label": "cup"}))
    place = plan(wm, ["constraint:place(c1,in,c2)"])[1]
    assert place.notes and "does not fit" in place.notes[0]


def test_a_kept_scene_starts_each_run_as_a_fresh_build(tiny):
    from lpmtool.execute import arm

    spec, wm, ids = tiny
    constraints = [f"constraint:place({ids['o1']},on,{ids['o2']})"]
    arm._kept.clear()
    fresh = execute_constraints(spec, wm, constraints, {c: t for t, c in ids.items()})
    again = execute_constraints(spec, wm, constraints, {c: t for t, c in ids.items()})  # the kept, restored scene
    assert fresh["simulated_steps"] == again["simulated_steps"]
    assert [c["reason"] for c in fresh["checks"]] == [c["reason"] for c in again["checks"]]


def test_the_hand_turns_away_from_a_tall_neighbour():
    from lpmtool.execute.plan import HAND_MARGIN, _hand, footprint, pick_yaw

    gear = {"obb": [np.array([0.0, 0.0, 0.01]), np.array([0.08, 0.08, 0.02]), np.eye(3)]}
    can = {"position": [0.0, 0.11, 0.125], "label": "chips_can"}  # 25 cm tall, 11 cm away along y
    wm = _wm(("c1", gear), ("c2", can))
    step = plan(wm, ["constraint:pick(c1)"])[0]
    hand = _hand(step.grasp, step.tool_yaw)
    assert hand.clearance(footprint(wm, "c2").outline()) >= HAND_MARGIN
    # alone, the hand lies along the object's long side
    assert pick_yaw(footprint(wm, "c1"), step.grasp, []) == pytest.approx(-np.pi / 2)


def test_a_cup_lying_in_a_pile_is_taken_on_its_side_not_on_its_rim():
    """The grasp of a registered cup follows its pose: upright, on the rim (the centre is over the opening); lying
    on its side, over its centre on the top of its side, like any object."""
    from lpmtool.execute.plan import footprint, grasp_point

    box = ([0.0, 0.1, 0.035], [0.08, 0.07, 0.07], np.eye(3).tolist())
    upright = {"position": [0.0, 0.1, 0.035], "orientation": [0.0, 0.0, 0.0, 1.0], "pose_model": "cup",
               "label": "cup", "obb": box}
    lying = {**upright, "orientation": [np.sin(np.pi / 4), 0.0, 0.0, np.cos(np.pi / 4)]}  # a quarter turn about x
    stand, lie = (footprint(_wm(("c1", p)), "c1") for p in (upright, lying))
    assert stand.is_cup and not lie.is_cup
    assert grasp_point(lie)[:2] == pytest.approx([0.0, 0.1]) and grasp_point(lie)[2] == pytest.approx(0.07)
    assert grasp_point(stand)[0] < -0.02  # on the rim, on the robot's side


def test_execute_takes_a_simulated_frames_folder_and_refuses_a_real_one(tmp_path, tiny):
    from lpmtool.grounder import Observations
    from lpmtool.observation_io import save_observation

    spec, wm, _ = tiny
    seen = []
    grounder = SimpleNamespace(observations=Observations(), ground=lambda source, text, **_: seen.append(source)
                               or SimpleNamespace(text=text, mode="adaptive", status="nothing", perceptual_symbols=[],
                                                  constraints=[], true_ids={}, message="no gear", clarification=None,
                                                  timings={}, world_model=wm))
    obs = world.get_observation("scene01")
    sim = save_observation(obs, tmp_path / "sim", scene="scene01")
    out = execute(grounder, str(sim), "pick up the gear")
    assert seen[0].scene == "scene01" and out["success"] is False and "no gear" in out["checks"][0]["reason"]
    real = save_observation(obs, tmp_path / "real")
    with pytest.raises(BadInput, match="no simulated scene"):
        execute(grounder, str(real), "pick up the gear")
