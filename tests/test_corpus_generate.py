"""The generator on hand-built tables (no rendering): unambiguity, sufficiency, range, determinism."""

from __future__ import annotations

import dataclasses

import pytest
from corpus_fixtures import FIXTURE, obj

from lpmtool.corpus.annotator import annotate
from lpmtool.corpus.generate import build
from lpmtool.corpus.meaning import interpret
from lpmtool.corpus.resolve import referents, views_of
from lpmtool.corpus.sufficiency import redundant, sufficient
from lpmtool.language import parse, parse_phrases

SECOND = [
    obj("o1", "cube", "green", 0.20, 0.35), obj("o2", "cube", "green", -0.10, 0.25),
    obj("o3", "gear", "green", 0.00, -0.05), obj("o4", "chips_can", "red", 0.22, -0.10),
    obj("o5", "master_chef_can", "blue", -0.20, -0.30), obj("o6", "ball", "orange", 0.05, 0.20),
    obj("o7", "cup", "white", -0.22, 0.05), obj("o8", "sugar_packet", "yellow", 0.15, -0.38),
    obj("o9", "pudding_box", "orange", -0.05, -0.42), obj("o10", "ball", "blue", 0.25, 0.10),
]
SCENES = [("fx01", FIXTURE, 1.0), ("fx02", SECOND, 1.0)]


@pytest.fixture(scope="module")
def built():
    return build(SCENES, 6, seed=3, candidates_per_scene=60)


def test_count_ids_and_uniqueness(built):
    assert [r.id for r in built.instructions] == [f"fx0{s}-{i:02d}" for s in (1, 2) for i in range(1, 7)]
    texts = [r.text for r in built.instructions]
    assert len(set(texts)) == len(texts)
    assert len(built.gold) == 2 * len(built.instructions)


def test_every_instruction_parses_to_its_tree_and_is_unambiguous_and_sufficient(built):
    scenes = dict((sid, objs) for sid, objs, _ in SCENES)
    gold = {(g.instruction, g.space): g.nodes for g in built.gold}
    for r in built.instructions:
        assert " ".join(str(parse(r.text)).split()) == r.tree
        objects = scenes[r.scene]
        a = annotate(r.text, objects)                      # raises if ambiguous
        assert a.perceptual == gold[(r.id, "perceptual")] and a.task == gold[(r.id, "task")]
        views = views_of(objects)
        actions = interpret(parse_phrases(r.text))["/"]
        for act in actions:
            found = referents(act.target, views)
            assert act.target.plural or len(found) == 1
        ok, why = sufficient(actions, views, a.root_perceptual)
        assert ok, (r.text, why)
        assert redundant(actions, views, a.root_perceptual) == []
        assert 1 <= len(a.root_perceptual) <= 7


def test_deterministic_per_seed(built):
    again = build(SCENES, 6, seed=3, candidates_per_scene=60)
    assert [r.text for r in again.instructions] == [r.text for r in built.instructions]
    other = build(SCENES, 6, seed=4, candidates_per_scene=60)
    assert [r.text for r in other.instructions] != [r.text for r in built.instructions]


def test_moving_an_object_changes_what_is_unambiguous():
    # with a second red sphere on the table "the red ball" is no longer said
    crowded = [*FIXTURE, dataclasses.replace(FIXTURE[2], id="o10", position=(-0.25, -0.1, 0.03))]
    texts = [r.text for r in build([("fx03", crowded, 1.0)], 6, seed=3, candidates_per_scene=60).instructions]
    assert not any(t.endswith("the red ball") or "the red ball " in t for t in texts)
