"""The one runtime chain: one observation loader for scene ids, spec paths and folders (noise included);
`Grounder.ground` serves every front end without its result being patched; `ground_world` is its last step;
true ids only through a mapper the caller passes, each scene's ground truth read once."""

from __future__ import annotations

import numpy as np
import pytest

from lpmtool import world
from lpmtool.errors import BadInput
from lpmtool.evaluation.matching import TrueIds
from lpmtool.grounder import Observations, Source
from lpmtool.observation_io import save_observation
from lpmtool.paths import scenes_dir


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    obs = world.get_observation("scene01")
    root = tmp_path_factory.mktemp("frames")
    return (save_observation(obs, root / "sim", scene="scene01"),  # a simulator frame: it records its scene
            save_observation(obs, root / "real"))  # a real frame: no scene, no ground truth


def test_scene_ids_spec_paths_and_folders_load_through_one_loader(folders):
    sim, real = folders
    loader = Observations()
    by_id, by_path = loader.load("scene01"), loader.load(str(scenes_dir() / "scene01.json"))
    from_folder, from_real = loader.load(str(sim)), loader.load(str(real))
    assert (by_id.scene, by_id.truth) == ("scene01", "scene01")
    assert (by_path.scene, by_path.truth) == ("scene01", str(scenes_dir() / "scene01.json"))
    assert (from_folder.scene, from_folder.truth) == ("scene01", "scene01")
    assert (from_real.scene, from_real.truth) == (None, None)
    assert np.array_equal(by_id.observation.rgb, from_folder.observation.rgb)
    assert np.array_equal(by_id.observation.depth, by_path.observation.depth, equal_nan=True)
    assert loader.load("scene01") is by_id  # read once


def test_the_loader_applies_the_noise_model_per_seed():
    loader = Observations()
    clean, noisy = loader.load("scene01"), loader.load("scene01", "kinect", 0)
    assert loader.load("scene01", "kinect", 0) is noisy and loader.load("scene01", "kinect", 1) is not noisy
    assert not np.array_equal(clean.observation.depth, noisy.observation.depth, equal_nan=True)
    assert "kinect" in noisy.note and clean.note is None
    with pytest.raises(BadInput, match="realsens"):
        loader.load("scene01", "realsens", 0)
    with pytest.raises(BadInput, match="unknown scene"):
        loader.load("scene99")


def test_true_ids_read_each_scenes_ground_truth_once(monkeypatch):
    from lpmtool.perception import Pipeline

    wm = Pipeline().perceive(world.get_observation("scene01"), ["cd:green", "rd:left"])
    reads = []
    real = world.get_ground_truth
    monkeypatch.setattr("lpmtool.world.get_ground_truth", lambda scene: reads.append(scene) or real(scene))
    mapper = TrueIds()
    first, second = mapper(wm, "scene01"), mapper(wm, "scene01")
    assert first == second and reads == ["scene01"]
    assert set(first) == {o.id for o in wm.objects} and any(v and v.startswith("o") for v in first.values())
    assert mapper(wm, None) == {o.id: None for o in wm.objects}  # a real frame


@pytest.mark.slow
def test_ground_takes_a_folder_and_fills_scene_and_true_ids_itself(folders):
    from chain_support import small_grounder

    sim, real = folders
    g = small_grounder()
    text = "pick up the green cup"
    by_id = g.ground("scene01", text, true_ids=TrueIds())
    by_folder = g.ground(str(sim), text, true_ids=TrueIds())
    assert (by_id.scene, by_folder.scene) == ("scene01", "scene01")
    assert by_id.status == by_folder.status == "grounded"
    assert by_folder.constraints == by_id.constraints and by_folder.true_ids == by_id.true_ids
    assert any(by_id.true_ids.values())
    plain = g.ground("scene01", text)  # no mapper: no true ids, the same answer
    assert plain.true_ids == {} and plain.constraints == by_id.constraints
    from_real = g.ground(str(real), text, true_ids=TrueIds())
    assert from_real.scene is None and set(from_real.true_ids.values()) == {None}
    in_memory = g.ground(Source(observation=g.observation("scene01")), text)
    assert in_memory.scene is None and in_memory.constraints == by_id.constraints


@pytest.mark.slow
def test_ground_world_is_the_chains_last_step(folders):
    from chain_support import small_grounder

    g = small_grounder()
    full = g.ground("scene01", "pick up the cup", complete=True)  # ambiguous: two cups
    last = g.ground_world(full.phrases, full.world_model, observation=g.observation("scene01"), complete=True)
    for key in ("status", "constraints", "candidates", "clarification", "alternatives", "nodes"):
        assert getattr(last, key) == getattr(full, key), key
    assert full.status == "ambiguous" and last.perceptual_symbols == [] and "t5_s" in last.timings


@pytest.mark.slow
def test_ground_world_without_pose_leaves_the_deferred_pose_and_gives_the_sg_root():
    """Exp 3's call (`pose=False`): the deferred pd:6dof stays undone (exp 3 times it apart), while the chain
    poses the referent; `root_constraints` are the SG's own root constraints."""
    from chain_support import small_grounder

    g = small_grounder()
    r = g.ground("scene01", "pick up the white cup")
    assert "pd:6dof|cd:white" in r.perceptual_symbols and r.status == "grounded"
    posed_by_chain = [o.id for o in r.world_model.objects if o.has("orientation")]
    assert posed_by_chain == [r.constraints[0][len("constraint:pick("):-1]]
    wm = g.pipeline.perceive(g.observation("scene01"), r.perceptual_symbols, defer_6dof=True)
    assert wm.deferred is not None
    last = g.ground_world(r.phrases, wm, pose=False)
    assert [o.id for o in last.world_model.objects if o.has("orientation")] == []
    assert last.root_constraints == g.sg.ground(r.phrases, wm).constraints == r.constraints
