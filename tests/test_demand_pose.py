"""Demand-driven 6-DOF pose (shared/ARCHITECTURE.md): in adaptive runs of the chain `pd:6dof` runs after
grounding, for the objects the constraints name; the constraints are those of posing everything."""

from __future__ import annotations

import numpy as np
import pytest

from lpmtool.corpus import load_corpus
from lpmtool.grounder import Grounder, constraint_objects

pytestmark = [pytest.mark.slow, pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")]

INSTRUCTIONS = load_corpus().instructions
SCENES = sorted({i.scene for i in INSTRUCTIONS})


@pytest.fixture(scope="module")
def grounder() -> Grounder:
    g = Grounder()
    g.pipeline.remember = False  # each run perceives afresh (the session memory is tested on its own)
    return g


@pytest.mark.parametrize("scene", SCENES)
def test_corpus_constraints_are_those_of_posing_everything(grounder, scene):
    for ins in (i for i in INSTRUCTIONS if i.scene == scene):
        grounder.demand_pose = False
        everything = grounder.ground(scene, ins.phrases)
        grounder.demand_pose = True
        demand = grounder.ground(scene, ins.phrases)
        assert (demand.status, sorted(demand.constraints)) == (everything.status, sorted(everything.constraints)), \
            ins.text
        named = set(constraint_objects(demand.constraints))
        full = {o.id: o for o in everything.world_model.objects}
        assert [o.id for o in demand.world_model.objects] == list(full)
        for o in demand.world_model.objects:
            if o.id in named and full[o.id].has("orientation"):
                # registered after grounding: the very pose the configuration's run would have given it
                assert np.array_equal(o.get("orientation"), full[o.id].get("orientation")), (ins.text, o.id)
                assert np.array_equal(o.get("position"), full[o.id].get("position"))
                assert o.provenance["orientation"] == full[o.id].provenance["orientation"]
            else:  # not named, or not asked for pd:6dof: a 3-DOF position at most, no registration
                assert not o.has("orientation") and not o.has("pose_model"), (ins.text, o.id)
                assert o.has("position") == full[o.id].has("position")
        if "deferred_pose_s" in demand.world_model.timings:
            t = demand.world_model.timings
            assert t["total_s"] >= t["deferred_pose_s"] > 0 and demand.timings["t2_s"] == t["total_s"]
    grounder.demand_pose = Grounder.demand_pose
