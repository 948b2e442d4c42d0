"""The generated gold corpora: construction types read from the parse, reference cases annotated leniently."""

from __future__ import annotations

import pytest
from corpus_fixtures import FIXTURE

from lpmtool.corpus.generated import construction_types, lenient_task_nodes, primary_type
from lpmtool.corpus.meaning import interpret
from lpmtool.corpus.resolve import views_of
from lpmtool.language import parse_phrases


@pytest.mark.parametrize("text, types", [
    ("pick up the cube that is on your left", {"relative", "region_in_relative"}),
    ("pick up the cube that is near the leftmost ball", {"relative", "superlative", "superlative_in_relative"}),
    ("pick up all the cubes on your left", {"plural", "region", "plural_kind_region"}),
    ("pick up all the objects on your left", {"plural", "region"}),
    ("pick up the red box", {"bare_box"}),
    ("pick up the crackers box", set()),
    ("pick up the cube that is near the ball and put the cup near the box",
     {"relative", "two_step", "two_step_relative", "place", "bare_box"}),
    ("pick up the ball and put the cube that is near the cup near the gear", {"relative", "two_step", "place"}),
    ("put the chips can near the gear", {"place"}),
])
def test_construction_types_come_from_the_parse(text, types):
    assert set(construction_types(parse_phrases(text))) == types


def test_primary_type_prefers_held_out_then_reference_status():
    types = construction_types(parse_phrases("pick up the cube that is on your left"))
    assert primary_type(types) == "region_in_relative"
    assert primary_type(types, "nothing") == "reference:nothing"
    assert primary_type(construction_types(parse_phrases("pick up the ball"))) == "seen:simple"


def test_lenient_nodes_ground_each_phrase_to_its_matches_and_each_command_per_match():
    phrases = parse_phrases("put the yellow cube near the gear")  # two gears in the fixture: o1, o6
    nodes = lenient_task_nodes(phrases, views_of(FIXTURE), interpret(phrases))
    # one constraint per match, as for a plural: the reference semantics, not the SG, calls it ambiguous
    assert nodes["/"] == nodes["/0"] == ["constraint:place(o8,near,o1)", "constraint:place(o8,near,o6)"]
    assert nodes["/0/1"] == ["object:o8"]
    assert nodes["/0/2"] == ["object:o1", "object:o6", "relation:near"]
    phrases = parse_phrases("pick up the white cup")
    assert lenient_task_nodes(phrases, views_of(FIXTURE), interpret(phrases))["/0/2"] == []


def test_modified_reference_cases_say_what_their_words_match_in_the_scene():
    import random

    from lpmtool.corpus.generated import _modified_reference_cases
    from lpmtool.corpus.resolve import matches

    wanted = {"nothing": 3, "ambiguous": 3, "grounded": 2}
    cases = _modified_reference_cases(FIXTURE, random.Random(0), set(), wanted)
    assert cases == _modified_reference_cases(FIXTURE, random.Random(0), set(), wanted)  # seeded
    views = views_of(FIXTURE)
    statuses = {status for _, status, _, _ in cases}
    assert statuses <= {"nothing", "ambiguous", "grounded"} and len(statuses) >= 2
    for text, status, perceptual, task in cases:
        phrases = parse_phrases(text)
        words = text.split()
        assert words[:3] == ["pick", "up", "the"] and any(w in ("near", "on", "in") for w in words[3:])
        n = len(matches(interpret(phrases)["/"][0].target, views))
        assert status == ("nothing" if n == 0 else "ambiguous" if n > 1 else "grounded"), text
        assert len(task["/"]) == n and set(perceptual) == set(phrases.addresses())
        if status == "grounded":
            assert words[3] == "object"  # the generator's unique NPs never say the bare "object"


def test_modified_reference_cases_report_under_their_own_type():
    types = construction_types(parse_phrases("pick up the object in the middle"))
    assert primary_type(types, "ambiguous", "reference_modified_ambiguous") == "reference:ambiguous+modifier"
    assert primary_type(types, "ambiguous", "reference_ambiguous") == "reference:ambiguous"
