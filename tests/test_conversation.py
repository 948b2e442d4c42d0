"""A conversation on the real chain (`lpmtool.conversation`): answers to the tool's question resolved among the
candidates only, and "it" across instructions, on scene01 (two cups: the green c? = o4 and the white one = o3).
The chain is the CI-sized one of `chain_support` (real scenes, perception, LPM and SG); right answers are in
true ids, mapped by the perception evaluator for scoring only."""

from __future__ import annotations

import pytest
from chain_support import small_grounder

from lpmtool.conversation import Conversation
from lpmtool.errors import BadInput
from lpmtool.evaluation.matching import TrueIds

TRUE_IDS = TrueIds()  # each scene's ground truth read once

pytestmark = [pytest.mark.slow, pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")]


@pytest.fixture(scope="module")
def grounder():
    return small_grounder()


def _true(result, constraints=None):
    out = []
    for c in (result.constraints if constraints is None else constraints):
        for o in result.world_model.objects:
            t = result.true_id(o.id)
            c = c.replace(f"({o.id})", f"({t})").replace(f"({o.id},", f"({t},").replace(f",{o.id})", f",{t})")
        out.append(c)
    return out


def _asked(talk):
    turn = talk.say("scene01", "pick up the cup")
    assert turn.result.status == "ambiguous" and turn.asked is not None
    assert sorted(turn.result.true_id(c) for c in turn.asked.candidates) == ["o3", "o4"]
    return turn


@pytest.mark.parametrize("answer, right", [("the white one", ["o3"]), ("the green cup", ["o4"]), ("both", ["o3", "o4"]),
                                           ("all of them", ["o3", "o4"])])
def test_an_answer_is_resolved_among_the_candidates(grounder, answer, right):
    talk = Conversation(grounder, true_ids=TRUE_IDS)
    asked = _asked(talk)
    turn = talk.say("scene01", answer)
    assert turn.kind == "answer" and turn.answered.number == asked.asked.number
    assert turn.result.status == "grounded"
    assert sorted(_true(turn.result)) == [f"constraint:pick({t})" for t in right]
    assert set(turn.chosen) <= set(asked.asked.candidates)


def test_ordinal_and_positional_answers_follow_the_question(grounder):
    talk = Conversation(grounder, true_ids=TRUE_IDS)
    asked = _asked(talk)
    second = asked.asked.listed[1]
    turn = talk.say("scene01", "the second")
    assert turn.chosen == [second] and turn.result.constraints == [f"constraint:pick({second})"]
    talk.say("scene01", "pick up the cup")
    turn = talk.say("scene01", "the leftmost")  # the leftmost of the two cups, not of every object
    assert len(turn.chosen) == 1 and turn.chosen[0] in asked.asked.candidates


def test_a_side_answer_picks_the_candidate_furthest_that_way(grounder):
    """"The left one", "the one on the left" and "on your left" are the leftmost of the candidates, as a person
    means them (not the table's left region, where neither cup of scene01 stands); the right ones the other."""
    chosen = {}
    for answer in ("the leftmost", "the left one", "the one on the left", "on your left", "the rightmost",
                   "the right one", "the one on the right", "on your right"):
        talk = Conversation(grounder, true_ids=TRUE_IDS)
        _asked(talk)
        turn = talk.say("scene01", answer)
        assert turn.result.status == "grounded", (answer, turn.result.message)
        chosen[answer] = turn.result.true_id(turn.chosen[0])
    assert {chosen[a] for a in ("the leftmost", "the left one", "the one on the left", "on your left")} == {"o3"}
    assert {chosen[a] for a in ("the rightmost", "the right one", "the one on the right", "on your right")} == {"o4"}


def test_an_answer_naming_a_region_perceives_the_regions(grounder):
    """"Pick up the cup" perceives no regions; "the one in the middle" needs them (perceived for the answer, on
    the same frame) and picks the cup that "pick up the cup in the middle" picks."""
    talk = Conversation(grounder, true_ids=TRUE_IDS)
    asked = _asked(talk)
    assert not any(s.startswith("rd:") for s in asked.result.world_model.configuration)
    turn = talk.say("scene01", "the one in the middle")
    assert turn.result.status == "grounded", turn.result.message
    direct = grounder.ground("scene01", "pick up the cup in the middle", true_ids=TRUE_IDS)
    assert direct.status == "grounded"
    assert _true(turn.result) == _true(direct)


@pytest.mark.parametrize("answer, right", [("the one near the master chef can", "o3"),
                                           ("the one near the bleach cleanser", "o4")])
def test_an_answer_naming_a_landmark_perceives_it(grounder, answer, right):
    """The adaptive world model of "pick up the cup" holds the cups only; the answer's landmark (10 cm from one
    cup, 39 cm or more from the other) is perceived for the answer, on the same frame, and picks that cup."""
    talk = Conversation(grounder, true_ids=TRUE_IDS)
    asked = _asked(talk)
    assert not any(o.get("label") in ("master_chef_can", "bleach_cleanser") for o in asked.result.world_model.objects)
    turn = talk.say("scene01", answer)
    assert turn.result.status == "grounded", turn.result.message
    assert [turn.result.true_id(c) for c in turn.chosen] == [right]
    assert _true(turn.result) == [f"constraint:pick({right})"]


def test_an_answer_that_fits_no_candidate_asks_again(grounder):
    talk = Conversation(grounder, true_ids=TRUE_IDS)
    asked = _asked(talk)
    turn = talk.say("scene01", "the red one")
    assert turn.result.status == "ambiguous" and turn.result.constraints == [] and turn.chosen == []
    assert "fits none of the candidates" in turn.result.message
    assert turn.asked is not None and turn.asked.candidates == asked.asked.candidates


def test_it_refers_to_the_last_referent_across_instructions(grounder):
    talk = Conversation(grounder, true_ids=TRUE_IDS)
    _asked(talk)
    talk.say("scene01", "the white one")
    turn = talk.say("scene01", "put it near the soccer ball")
    assert turn.kind == "instruction" and turn.result.status == "grounded"
    assert _true(turn.result) == ["constraint:place(o3,near,o12)"]
    with pytest.raises(BadInput, match="refers to nothing said before it"):
        Conversation(grounder, true_ids=TRUE_IDS).say("scene01", "put it near the soccer ball")


def test_a_new_instruction_drops_the_open_question(grounder):
    talk = Conversation(grounder, true_ids=TRUE_IDS)
    _asked(talk)
    turn = talk.say("scene01", "pick up the white cup")
    assert turn.kind == "instruction" and turn.answered is None
    assert turn.result.status == "grounded" and talk.pending is None


def test_the_shell_answers_its_question_and_says_which_in_json(grounder):
    import json

    from lpmtool.commands.shell import Session

    lines: list[str] = []
    session = Session(grounder, scene="scene01", as_json=True, out=lines.append, err=lines.append)
    for line in ("pick up the cup", "the white one", "put it near the soccer ball"):
        session.handle(line)
    asked, answer, follow = (json.loads(x) for x in lines)
    assert asked["status"] == "ambiguous" and asked["question"]["number"] == 1 and asked["answered"] is None
    assert answer["kind"] == "answer" and answer["answered"]["number"] == 1 and answer["question"] is None
    assert answer["constraints"] == [f"constraint:pick({answer['chosen'][0]})"]
    assert follow["kind"] == "instruction" and follow["status"] == "grounded" and follow["answered"] is None
    text: list[str] = []
    session = Session(grounder, scene="scene01", out=text.append, err=text.append)
    session.handle("pick up the cup")
    session.handle("the white one")
    assert any(x.startswith("answer        'the white one' to question 1") for x in text)
    assert any(x.startswith("resolved      constraint:pick(") for x in text)
