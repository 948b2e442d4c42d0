"""The chain means what the words mean: the issue's examples, end to end, with their right answers.

Everything is real (PyBullet scenes, the perception pipeline, the LPM and the SG model trained on the shipped
corpus plus the first scenes of the generated training corpus, the reference semantics); only the label
network is a small one fitted on the crops of the scenes used here (the shipped one takes minutes), as in
`test_experiments_real`. The right answers are the gold annotator's on each scene's ground truth (true ids);
the chain's world-model ids are mapped to true ids by the perception evaluator, for scoring only.
"""

from __future__ import annotations

import pytest

from lpmtool.corpus.annotator import annotate
from lpmtool.corpus.resolve import Unresolved
from lpmtool.world import get_ground_truth

pytestmark = [pytest.mark.slow, pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")]

SCENES = ("scene01", "scene02", "scene03", "scene08")
GENERATED_SCENES = 20


def _small_label_model():
    import numpy as np

    from lpmtool.evaluation.label_training import _candidates_world_model
    from lpmtool.evaluation.matching import match_objects
    from lpmtool.perception.label import LabelClassifier, crops
    from lpmtool.symbols.vocabulary import label_of
    from lpmtool.world import get_observation

    x, y = [], []
    for scene in [f"scene{i:02d}" for i in range(1, 11)]:  # every corpus scene: a few hundred crops
        obs, truth = get_observation(scene), get_ground_truth(scene)
        wm = _candidates_world_model(obs)
        by_id = {o.id: o for o in truth.objects}
        for cand, true in match_objects(wm, truth).items():
            t = by_id[true]
            x.append(crops(obs.rgb, [wm.object(cand).pixels])[0])
            y.append(label_of(t.label, t.kind))
    return LabelClassifier(max_iter=500).fit(np.stack(x), y)


@pytest.fixture(scope="module")
def grounder():
    from lpmtool.grounder import Grounder
    from lpmtool.models.lpm import LanguagePerceptionModel
    from lpmtool.models.sg import SymbolGroundingModel
    from lpmtool.models.training import SG_NEGATIVE_BUDGET, production_instructions, sg_examples
    from lpmtool.perception import Pipeline

    label = _small_label_model()
    pipeline = Pipeline(label_model=label)
    train = production_instructions(generated_scenes=GENERATED_SCENES)
    lpm = LanguagePerceptionModel().fit(train)
    sg = SymbolGroundingModel(negative_budget=SG_NEGATIVE_BUDGET).fit(
        sg_examples(train, sg_world="both", pipeline=pipeline))
    g = Grounder.of(lpm, sg)
    g.pipeline = pipeline
    return g


def _gold(scene: str, text: str) -> tuple[str, list[str]]:
    try:
        return "grounded", annotate(text, get_ground_truth(scene).objects).constraints
    except Unresolved as exc:
        return ("nothing" if "matches no object" in str(exc) else "ambiguous"), []


def _true(result) -> list[str]:
    out = []
    for c in result.constraints:
        for o in result.world_model.objects:
            c = c.replace(f"({o.id})", f"({result.true_id(o.id)})").replace(f"({o.id},", f"({result.true_id(o.id)},")
            c = c.replace(f",{o.id})", f",{result.true_id(o.id)})")
        out.append(c)
    return out


EXAMPLES = [
    ("scene01", "pick up the gear"),                        # no gear: was six picks, one per cylinder
    ("scene01", "put the yellow cube in the white cup"),    # was two places (the cup and the bleach bottle)
    ("scene08", "put the orange box near the cup"),         # one cup: one place, not one per cylinder
    ("scene01", "pick up the cube that is on your right"),  # a region inside a relative clause
    ("scene03", "pick up the cube that is on your left"),
    ("scene02", "pick up the red cube"),                    # not the crackers box
    ("scene02", "pick up the box"),                         # a bare "box" is a boxed product
    ("scene01", "pick up the orange box"),
    ("scene01", "pick up the cup"),                         # two cups: ambiguous
    ("scene01", "pick up the box"),                         # two boxes: ambiguous
]


#: Answers this test's small models (20 generated scenes, a label network fitted on the corpus scenes' crops)
#: get wrong while the production models (`lpmtool train`) get them right (`benchmarks/generalization.py`, the
#: issue note): reported as xfail when wrong, so that a regression elsewhere still fails the test.
KNOWN_SMALL_MODEL_MISSES = {("scene03", "pick up the cube that is on your left", True)}


@pytest.mark.parametrize("complete", [False, True], ids=["adaptive", "complete"])
@pytest.mark.parametrize("scene, text", EXAMPLES)
def test_the_issue_examples_get_their_right_answer(grounder, scene, text, complete):
    status, constraints = _gold(scene, text)
    r = grounder.ground(scene, text, complete=complete)
    if (scene, text, complete) in KNOWN_SMALL_MODEL_MISSES and (r.status, sorted(_true(r))) != (status, sorted(constraints)):
        pytest.xfail(f"small test model: {r.status} {r.message}")
    assert r.status == status, (r.status, r.constraints, r.message)
    assert sorted(_true(r)) == sorted(constraints)
    if status != "grounded":
        assert r.constraints == []
        assert r.message


def test_an_absent_referent_names_the_phrase(grounder):
    for complete in (False, True):
        r = grounder.ground("scene01", "pick up the gear", complete=complete)
        assert r.status == "nothing" and r.constraints == []
        assert r.message == "nothing in the world model is a gear"


def test_an_ambiguous_referent_asks_with_alternatives_that_ground_uniquely(grounder):
    from lpmtool.language import parse_phrases

    for complete in (False, True):
        r = grounder.ground("scene01", "pick up the cup", complete=complete)
        assert r.status == "ambiguous" and r.constraints == []
        assert sorted(r.true_id(c) for c in r.candidates) == ["o3", "o4"]
        assert r.clarification.startswith("which cup: ")
        assert r.alternatives  # at least one candidate described; a candidate without a checked one is named
        for cid, text in r.alternatives.items():
            assert text in r.clarification
            phrases = parse_phrases(f"pick up {text}")  # it parses
            assert grounder.describe(text, r.world_model) == [cid]  # and grounds to exactly that candidate
            answer = grounder.ground("scene01", phrases, complete=complete)
            assert [r.true_id(cid)] == [answer.true_id(c) for c in answer.referents_of_target()]


def test_ground_json_has_status_candidates_and_true_ids(grounder):
    r = grounder.ground("scene01", "put the yellow cube in the white cup")
    out = r.to_json()
    assert out["status"] == "grounded" and out["clarification"] is None and out["candidates"] == []
    assert all("true_id" in o for o in out["objects"])
    assert {o["true_id"] for o in out["objects"]} >= {"o1", "o3"}
