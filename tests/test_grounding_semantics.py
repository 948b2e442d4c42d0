"""The chain means what the words mean: the issue's examples, end to end, with their right answers.

Everything is real (PyBullet scenes, the perception pipeline, the LPM and the SG model trained on the shipped
corpus plus the first scenes of the generated training corpus, the reference semantics); only the label
network is a small one fitted on the crops of the scenes used here (the shipped one takes minutes), as in
`test_experiments_real`. The right answers are the gold annotator's on each scene's ground truth (true ids);
the chain's world-model ids are mapped to true ids by the perception evaluator, for scoring only.
"""

from __future__ import annotations

import pytest
from chain_support import small_grounder

from lpmtool.corpus.annotator import annotate
from lpmtool.corpus.resolve import Unresolved
from lpmtool.evaluation.matching import TrueIds
from lpmtool.world import get_ground_truth

TRUE_IDS = TrueIds()  # each scene's ground truth read once

pytestmark = [pytest.mark.slow, pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")]

@pytest.fixture(scope="module")
def grounder():
    return small_grounder()


def _gold(scene: str, text: str) -> tuple[str, list[str]]:
    try:
        return "grounded", annotate(text, get_ground_truth(scene).objects).constraints
    except Unresolved as exc:
        return ("nothing" if "matches no object" in str(exc) else "ambiguous"), []


def _true(result) -> list[str]:
    from lpmtool.symbols import parse_task_symbol

    return [parse_task_symbol(c).renamed(lambda o: str(result.true_id(o))).name for c in result.constraints]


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
    ("scene03", "pick up the bleach bottle"),               # a person's name for it: was both bottles
    ("scene03", "put the mustard bottle near the chef can"),
    ("scene01", "pick up the left cup"),                     # of the two cups, the one furthest left
    ("scene01", "pick up the right cup"),
]


#: Answers this test's small models (`chain_support.GENERATED_SCENES` generated scenes, the shipped label network)
#: get wrong while the production models (`lpmtool train`) get them right: asserted on the shipped models in
#: test_shipped_accuracy.py, left out here (a case that may fail is no test). None now: the three left out
#: before (the cube on your left in scene03, complete; on your right in scene01, both modes) are right with 5,
#: 10 and 20 generated scenes.
SMALL_MODEL_MISSES: set[tuple[str, str, bool]] = set()


@pytest.mark.parametrize("scene, text, complete", [
    pytest.param(scene, text, complete, id=f"{scene}-{text}-{'complete' if complete else 'adaptive'}")
    for scene, text in EXAMPLES for complete in (False, True) if (scene, text, complete) not in SMALL_MODEL_MISSES])
def test_the_issue_examples_get_their_right_answer(grounder, scene, text, complete):
    status, constraints = _gold(scene, text)
    r = grounder.ground(scene, text, complete=complete, true_ids=TRUE_IDS)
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
        r = grounder.ground("scene01", "pick up the cup", complete=complete, true_ids=TRUE_IDS)
        assert r.status == "ambiguous" and r.constraints == []
        assert sorted(r.true_id(c) for c in r.candidates) == ["o3", "o4"]
        assert r.clarification.startswith("which cup: ")
        assert r.alternatives  # at least one candidate described; a candidate without a checked one is named
        # the question may name them by colour in adaptive mode too: perceived for the candidates alone
        assert all(r.world_model.object(c).has("color") for c in r.candidates)
        for cid, text in r.alternatives.items():
            assert text in r.clarification
            phrases = parse_phrases(f"pick up {text}")  # it parses
            assert grounder.describe(text, r.world_model) == [cid]  # and grounds to exactly that candidate
            answer = grounder.ground("scene01", phrases, complete=complete, true_ids=TRUE_IDS)
            assert [r.true_id(cid)] == [answer.true_id(c) for c in answer.referents_of_target()]


def test_ground_json_has_status_candidates_and_true_ids(grounder):
    r = grounder.ground("scene01", "put the yellow cube in the white cup", true_ids=TRUE_IDS)
    out = r.to_json()
    assert out["status"] == "grounded" and out["clarification"] is None and out["candidates"] == []
    assert all("true_id" in o for o in out["objects"])
    assert {o["true_id"] for o in out["objects"]} >= {"o1", "o3"}
