"""The extended grammar's constructions in the generated corpora: the annotator's new nouns, extension cases
made from a scene's ground truth, surface variants that keep their original's gold, and their types."""

from __future__ import annotations

import random

import pytest

from lpmtool.corpus.annotator import annotate
from lpmtool.corpus.generated import (
    HELD_OUT,
    _extension_cases,
    construction_types,
    primary_type,
    surface_types,
)
from lpmtool.corpus.resolve import Unresolved, views_of
from lpmtool.language import parse_phrases
from lpmtool.world import get_ground_truth


@pytest.fixture(scope="module")
def scene01():
    return get_ground_truth("scene01").objects


def test_the_annotator_reads_plurals_of_every_noun_and_bare_heads(scene01):
    views = views_of(scene01)
    gears = sorted(v.id for v in views if v.label == "gear")
    cylinders = sorted(v.id for v in views if v.geometry == "cylinder")
    assert not gears  # scene01 has none: a plural that matches nothing is unresolved
    with pytest.raises(Unresolved, match="'all the gears' matches no object"):
        annotate("pick up all the gears", scene01)
    cans = sorted(v.id for v in views if v.label in ("chips_can", "master_chef_can"))
    assert len(cans) >= 2
    assert sorted(annotate("pick up the cans", scene01).constraints) == sorted(f"constraint:pick({i})" for i in cans)
    assert sorted(annotate("grab the cylinders", scene01).constraints) == sorted(f"constraint:pick({i})" for i in cylinders)
    bottles = [v.id for v in views if v.label in ("bleach_cleanser", "mustard_sauce_bottle")]
    if len(bottles) == 1:
        assert annotate("pick up the bottle", scene01).constraints == [f"constraint:pick({bottles[0]})"]
    else:
        with pytest.raises(Unresolved):
            annotate("pick up the bottle", scene01)


def test_extension_cases_are_grounded_and_use_the_new_nouns(scene01):
    cases = _extension_cases(scene01, random.Random(1), set(), {"plural": 3, "bare": 3})
    assert cases
    for text, status, perceptual, task in cases:
        types = construction_types(parse_phrases(text, "extended"))
        assert status == "grounded" and {"plural_new_noun", "bare_noun"} & set(types), text
        assert perceptual["/"], text  # a pick needs perception
        assert [c for c in task["/"] if c.startswith("constraint:")], text
        assert primary_type(types) in HELD_OUT


@pytest.mark.parametrize("text, types", [
    ("grab the red cube", ("synonym",)),
    ("put the cube next to the ball", ("synonym",)),
    ("pick up the red cube and put it near the ball", ("pronoun",)),
    ("pick up red cube", ("no_determiner",)),
    ("take cup", ("no_determiner", "synonym")),
    ("pick up the red cube", ()),
])
def test_surface_types_are_read_from_the_text(text, types):
    assert surface_types(text) == types


def test_construction_types_name_the_new_nouns():
    assert "plural_new_noun" in construction_types(parse_phrases("pick up all the red gears", "extended"))
    assert "bare_noun" in construction_types(parse_phrases("put the red cube near the can", "extended"))
    assert "plural_new_noun" not in construction_types(parse_phrases("pick up the red cubes", "extended"))
