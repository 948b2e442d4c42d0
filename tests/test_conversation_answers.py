"""How `Conversation.choose` reads the answers that need no grounding: every candidate, both, ordinals, ids."""

from __future__ import annotations

import pytest

from lpmtool.conversation import Conversation, Question, _Pending
from lpmtool.errors import BadInput


def _pending(candidates, listed=None):
    q = Question(1, "which ball: the white ball, the leftmost ball or the green ball?", "the ball", list(candidates),
                 list(listed or candidates))
    return _Pending(q, None, None, {}, {}, "/0/2")


@pytest.mark.parametrize("answer", ["all of them", "all", "each of them", "All of them."])
def test_every_candidate(answer):
    assert Conversation(None).choose(answer, _pending(["c1", "c2", "c3"])) == ["c1", "c2", "c3"]


def test_both_needs_two_candidates():
    assert Conversation(None).choose("both", _pending(["c1", "c2"])) == ["c1", "c2"]
    with pytest.raises(BadInput, match="'both' fits two, but 'the ball' has 3 candidates"):
        Conversation(None).choose("both", _pending(["c1", "c2", "c3"]))


def test_ordinals_count_the_alternatives_as_the_question_listed_them():
    p = _pending(["c1", "c2", "c3"], listed=["c3", "c1", "c2"])
    talk = Conversation(None)
    assert [talk.choose(a, p) for a in ("the first", "the second", "the last", "second one")] == [["c3"], ["c1"], ["c2"], ["c1"]]
    with pytest.raises(BadInput, match="the question offered 3"):
        talk.choose("the fifth", p)


def test_a_candidate_id_is_an_answer_and_no_question_is_bad_input():
    assert Conversation(None).choose("c2", _pending(["c1", "c2"])) == ["c2"]
    with pytest.raises(BadInput, match="there is no question to answer"):
        Conversation(None).choose("the white one")
