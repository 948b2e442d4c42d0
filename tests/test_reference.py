"""Reference semantics over SG groundings (`lpmtool.reference`), on hand-built world models.

The SG groundings are given by hand here (what the model would output), so these tests pin down the
determiner semantics alone: one object for "the X", every match for plurals, one landmark for a place,
`nothing` / `ambiguous` with no constraint, and a clarification whose alternatives are checked.
"""

from __future__ import annotations

import pytest

from lpmtool.language import parse_phrases
from lpmtool.reference import object_phrases, resolve
from lpmtool.world_model import PerceivedObject, WorldModel


def _wm(*objs: tuple[str, str, tuple[float, float, float]]) -> WorldModel:
    return WorldModel(scene_id="hand", configuration=[], objects=[
        PerceivedObject(i, {"color": c, "geometry": "cylinder", "label": "cup", "position": p}) for i, c, p in objs])


WM = _wm(("c1", "white", (0.1, 0.3, 0.0)), ("c2", "white", (0.2, -0.3, 0.0)), ("c3", "green", (0.0, 0.0, 0.0)))


def _describe_by_hand(text: str) -> list[str]:
    """What a perfect SG model grounds these descriptions to in WM."""
    truth = {"the green cup": ["c3"], "the leftmost white cup": ["c1"], "the rightmost white cup": ["c2"],
             "the leftmost cup": ["c1"], "the rightmost cup": ["c2"], "the nearest cup": ["c3"]}
    return truth.get(text, ["c1", "c2"])


def test_object_phrases_read_number_from_the_parse():
    ops = object_phrases(parse_phrases("put the red cubes that are near the ball in the cup".replace("are", "is")))
    assert [(o.text, o.number) for o in ops] == [("the red cubes that is near the ball", "every"),
                                                ("the ball", "one"), ("the cup", "one")]
    ops = object_phrases(parse_phrases("pick up all the cubes on your left"))
    assert [(o.text, o.number) for o in ops] == [("all the cubes on your left", "every")]  # "your left" is a region


def test_one_match_grounds_and_keeps_only_constraints_on_the_referents():
    phrases = parse_phrases("pick up the green cup")
    r = resolve(phrases, {"/0/2": ["object:c3"]}, ["constraint:pick(c3)", "constraint:pick(c1)"], WM)
    assert (r.status, r.constraints, r.candidates, r.clarification) == ("grounded", ["constraint:pick(c3)"], [], None)


def test_no_match_is_nothing_naming_the_phrase_and_no_constraint():
    phrases = parse_phrases("pick up the gear")
    r = resolve(phrases, {"/0/2": []}, ["constraint:pick(c1)"], WM)
    assert r.status == "nothing" and r.constraints == []
    assert r.message == "nothing in the world model is a gear"


def test_several_matches_for_the_is_ambiguous_with_a_checked_question():
    phrases = parse_phrases("pick up the white cup")
    r = resolve(phrases, {"/0/2": ["object:c1", "object:c2"]},
                ["constraint:pick(c1)", "constraint:pick(c2)"], WM, describe=_describe_by_hand)
    assert r.status == "ambiguous" and r.constraints == [] and r.candidates == ["c1", "c2"]
    assert r.alternatives == {"c1": "the leftmost white cup", "c2": "the rightmost white cup"}
    assert r.clarification == "which cup: the leftmost white cup or the rightmost white cup?"
    for cid, text in r.alternatives.items():  # every alternative parses and grounds to exactly its candidate
        parse_phrases(f"pick up {text}")
        assert _describe_by_hand(text) == [cid]


def test_an_unchecked_description_is_never_offered():
    phrases = parse_phrases("pick up the white cup")
    r = resolve(phrases, {"/0/2": ["object:c1", "object:c2"]}, [], WM, describe=lambda text: ["c1", "c2"])
    assert r.status == "ambiguous" and r.alternatives == {}
    assert "c1, c2" in r.clarification


def test_a_place_needs_exactly_one_landmark():
    phrases = parse_phrases("put the green cup in the white cup")
    nodes = {"/0/1": ["object:c3"], "/0/2": ["object:c1", "object:c2", "relation:in"],
             "/0/2/1": ["object:c1", "object:c2"]}
    r = resolve(phrases, nodes, ["constraint:place(c3,in,c1)", "constraint:place(c3,in,c2)"], WM,
                describe=_describe_by_hand)
    assert r.status == "ambiguous" and r.constraints == [] and r.phrase == "the white cup"


@pytest.mark.parametrize("text", ["pick up the white cups", "pick up all the cups"])
def test_plurals_take_every_match(text):
    phrases = parse_phrases(text)
    address = object_phrases(phrases)[0].address
    r = resolve(phrases, {address: ["object:c1", "object:c2"]}, ["constraint:pick(c1)", "constraint:pick(c2)"], WM)
    assert r.status == "grounded" and r.constraints == ["constraint:pick(c1)", "constraint:pick(c2)"]


def test_a_landmark_that_matches_nothing_is_named_first():
    phrases = parse_phrases("pick up the cup that is near the ball")
    op_addresses = [o.address for o in object_phrases(phrases)]
    r = resolve(phrases, dict.fromkeys(op_addresses, []), [], WM)
    assert r.status == "nothing" and r.phrase == "the ball"


def test_an_adaptive_world_model_says_what_it_lacks():
    wm = WorldModel(scene_id="hand", configuration=[], objects=[
        PerceivedObject("c1", {"geometry": "cylinder"}), PerceivedObject("c2", {"geometry": "cylinder"})])
    phrases = parse_phrases("pick up the leftmost white cup")
    r = resolve(phrases, {"/0/2": []}, [], wm)
    assert r.status == "nothing"
    assert r.message == ("nothing in the world model matches 'the leftmost white cup'; the world model lacks the "
                         "position of c1, c2 and the colour of c1, c2, which 'the leftmost white cup' needs")


def test_a_command_without_its_constraint_is_not_half_answered():
    phrases = parse_phrases("pick up the green cup and put the green cup near the white cup")
    nodes = {o.address: ["object:c3"] if o.text == "the green cup" else ["object:c1"]
             for o in object_phrases(phrases)}
    r = resolve(phrases, nodes, ["constraint:pick(c3)"], WM)
    assert r.status == "nothing" and r.constraints == []
    assert r.message == "the grounding model found no place constraint for 'put the green cup near the white cup'"


def test_a_question_about_an_unrecognised_object_says_so():
    """A candidate labelled `other` (no catalogue model explains it) is named as not recognised, not as one
    that words cannot tell apart."""
    from types import SimpleNamespace

    from lpmtool.reference import _question

    op = SimpleNamespace(noun="cup", text="the cup")
    q = _question(op, ["c3", "c7"], {}, ["c7"])
    assert "cannot tell them apart" in q and "c7" in q
    q = _question(op, ["c3", "c7"], {}, ["c3", "c7"])
    assert "cannot tell them apart" not in q and q.endswith("c3, c7 are not an object I recognise")
    q = _question(op, ["c3", "c7"], {"c3": "the red cup"}, ["c7"])
    assert q == "which cup: the red cup? (c7 is not an object I recognise)"
    assert _question(op, ["c3", "c7"], {"c3": "the red cup"}) == "which cup: the red cup? (I cannot describe c7 uniquely)"
