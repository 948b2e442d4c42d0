"""Ordinals, relational superlatives and "them" in the extended grammar: their canonical words and selections,
the reference semantics' choice on hand-built world models, the gold annotator's, and the generator's cases."""

from __future__ import annotations

import random
from types import SimpleNamespace

import pytest

from lpmtool.corpus.annotator import annotate
from lpmtool.errors import BadInput
from lpmtool.language import parse_canonical, parse_phrases
from lpmtool.reference import object_phrases, resolve
from lpmtool.world_model import PerceivedObject, WorldModel


def _wm(*objs) -> WorldModel:
    return WorldModel(scene_id="hand", configuration=[], objects=[
        PerceivedObject(i, {"color": c, "label": label, "position": p}) for i, c, label, p in objs])


# three cubes from left (+y) to right, a cup near the rightmost one, a ball far on the left
WM = _wm(("c1", "green", "cube", (0.10, 0.30, 0.02)), ("c2", "red", "cube", (0.20, 0.05, 0.02)),
         ("c3", "green", "cube", (0.05, -0.25, 0.02)), ("c4", "white", "cup", (0.10, -0.35, 0.05)),
         ("c5", "blue", "ball", (0.30, 0.35, 0.05)))
CUBES = ["object:c1", "object:c2", "object:c3"]


def _canon(text: str):
    c = parse_canonical(text, "extended")
    return " ".join(c.tree.leaves()), c


@pytest.mark.parametrize(("said", "reads"), [
    ("pick up the second cube from the left", "pick up the cube"),
    ("pick up the third gear", "pick up the gear"),
    ("put the second red cube from the right in the cup", "put the red cube in the cup"),
    ("pick up the cube closest to the cup", "pick up the cube near the cup"),
    ("put the ball farthest from the can near the red cube", "put the ball near the can near the red cube"),
    ("pick up the ball closest to you", "pick up the nearest ball"),
    ("pick up the red ball farthest from you", "pick up the farthest red ball"),
])
def test_what_the_models_read(said, reads):
    assert _canon(said)[0] == reads


def test_selections_record_the_choice():
    _, c = _canon("pick up the second cube from the right")
    (sel,) = c.selections.values()
    assert (sel.kind, sel.index, sel.side, sel.text) == ("ordinal", 2, "right", "the second cube from the right")
    _, c = _canon("pick up the third gear")
    assert next(iter(c.selections.values())).side == "left"  # counted from the left unless said
    _, c = _canon("pick up the cube farthest from the cup")
    sel = c.selections["/0/2"]
    assert (sel.kind, sel.inner, sel.landmark) == ("farthest", "/0/2/0", "/0/2/1/1")
    assert c.tree[(0, 2, 1, 1)].leaves() == ["the", "cup"]
    assert _canon("pick up the ball closest to you")[1].selections == {}  # the paper's "nearest"


@pytest.mark.parametrize(("said", "why"), [
    ("put the ball closest to the cup", "compares the objects of a noun phrase"),
    ("pick up you", "is the robot"),
    ("pick up the second cube from the left near the ball", "cannot take a further modifier"),
    ("pick up the nearest ball closest to you", "second superlative"),
])
def test_misuse_is_a_one_line_bad_input(said, why):
    with pytest.raises(BadInput, match=why):
        parse_canonical(said, "extended")


def test_them_takes_the_nearest_plural_target_and_it_the_singular():
    c = parse_canonical("pick up the cube and pick up the balls and put them near the cup and put it on the box",
                        "extended")
    said = " ".join(c.tree.leaves())
    assert said.endswith("put the balls near the cup and put the cube on the box")
    assert sorted(c.links.values()) == ["/0/0/0/0/2", "/0/0/0/2/2"]


def _resolve(text: str, nodes_by_text: dict[str, list[str]], inner: list[str] | None = None):
    phrases = parse_phrases(text, "extended")
    nodes = {o.address: nodes_by_text[o.text] for o in object_phrases(phrases) if o.text in nodes_by_text}
    for sel in phrases.selections.values():
        if sel.inner:
            nodes[sel.inner] = inner or []
    return resolve(phrases, nodes, [], WM)


@pytest.mark.parametrize(("text", "picked"), [
    ("pick up the second cube from the left", "c2"),
    ("pick up the first cube", "c1"),
    ("pick up the third cube", "c3"),
    ("pick up the second cube from the right", "c2"),
    ("pick up the first cube from your right", "c3"),
])
def test_an_ordinal_counts_the_cubes_by_perceived_position(text, picked):
    r = _resolve(text, {"the cube": CUBES})
    assert (r.status, r.constraints) == ("grounded", [f"constraint:pick({picked})"])


def test_an_ordinal_beyond_the_count_is_nothing_saying_how_many():
    r = _resolve("pick up the fourth cube", {"the cube": CUBES})
    assert (r.status, r.message) == ("nothing", "'the fourth cube': 3 objects fit 'the cube' (c1, c2, c3), not 4")


@pytest.mark.parametrize(("text", "chosen"), [
    ("pick up the cube closest to the cup", "c3"),
    ("pick up the cube farthest from the cup", "c1"),
])
def test_a_relational_superlative_picks_among_the_inner_nps_objects(text, chosen):
    # the SG grounded the canonical "the cube near the cup" to one cube (or none): the choice is the reference's
    r = _resolve(text, {"the cube near the cup": [], "the cup": ["object:c4"]}, inner=CUBES)
    assert (r.status, r.constraints) == ("grounded", [f"constraint:pick({chosen})"])


def test_a_relational_superlative_in_a_put_places_the_chosen_object_at_the_landmark():
    r = _resolve("put the cube farthest from the cup near the ball",
                 {"the cube near the cup": ["object:c3"], "the cup": ["object:c4"], "the ball": ["object:c5"]},
                 inner=CUBES)
    assert (r.status, r.constraints) == ("grounded", ["constraint:place(c1,near,c5)"])


def test_a_relational_superlative_asks_about_an_ambiguous_landmark_first():
    wm_two_cups = _wm(*[(o.id, o.get("color"), o.get("label"), o.get("position")) for o in WM.objects],
                      ("c6", "white", "cup", (0.1, 0.4, 0.05)))
    phrases = parse_phrases("pick up the cube closest to the cup", "extended")
    sel = next(iter(phrases.selections.values()))
    nodes = {"/0/2": [], sel.inner: CUBES, sel.landmark: ["object:c4", "object:c6"]}
    r = resolve(phrases, nodes, [], wm_two_cups)
    assert r.status == "ambiguous" and r.candidates == ["c4", "c6"]
    # answered (the conversation fixes the landmark): the cube closest to that cup
    r = resolve(phrases, nodes, [], wm_two_cups, fixed={sel.landmark: ["c6"]})
    assert (r.status, r.constraints) == ("grounded", ["constraint:pick(c1)"])


def test_them_takes_the_referents_of_the_earlier_plural():
    c = parse_canonical("pick up the green cubes and put them near the ball", "extended")
    phrases = c.phrases()
    first, copy = [o.address for o in object_phrases(phrases) if o.text == "the green cubes"]
    nodes = {first: ["object:c1", "object:c3"], copy: ["object:c1"],
             next(o.address for o in object_phrases(phrases) if o.text == "the ball"): ["object:c5"]}
    roots = ["constraint:pick(c1)", "constraint:pick(c3)", "constraint:place(c1,near,c5)",
             "constraint:place(c3,near,c5)"]
    r = resolve(phrases, nodes, roots, WM, links=c.links)
    assert (r.status, r.constraints) == ("grounded", roots)


def _true(i, kind, color, xy):
    return SimpleNamespace(id=i, label=None, kind=kind, color=color, geometry="cuboid" if kind == "cube" else "cylinder",
                           region="center", position=(xy[0], xy[1], 0.02), extent=(0.05, 0.05, 0.05), aabb=None)


TRUTH = [_true("o1", "cube", "green", (0.1, 0.3)), _true("o2", "cube", "red", (0.2, 0.05)),
         _true("o3", "cube", "green", (0.05, -0.25)), _true("o4", "cup", "white", (0.1, -0.35))]


@pytest.mark.parametrize(("text", "gold"), [
    ("pick up the second cube from the left", ["constraint:pick(o2)"]),
    ("pick up the third cube from the right", ["constraint:pick(o1)"]),
    ("pick up the cube closest to the cup", ["constraint:pick(o3)"]),
    ("put the cube farthest from the cup near the white cup", ["constraint:place(o1,near,o4)"]),
    ("pick up the cube closest to you", ["constraint:pick(o3)"]),
])
def test_the_gold_annotator_reads_the_same_choice(text, gold):
    ann = annotate(parse_phrases(text, "extended"), TRUTH)
    assert ann.constraints == gold
    # an ordinal or a relational superlative needs every candidate's position: a pose conditioned on the class
    assert any(s.startswith("pd:") and s.endswith("ld:cube") for s in ann.root_perceptual)


def test_the_generator_makes_selection_cases_that_ground_uniquely():
    from lpmtool.corpus.generated_cases import _selection_cases, surface_types

    cases = _selection_cases(TRUTH, random.Random(0), set(), {"ordinal": 1, "relational": 1, "robot": 0, "them": 0})
    assert [surface_types(t) for t, *_ in cases] == [("ordinal",), ("relational_superlative",)]
    for text, status, _, task in cases:
        assert status == "grounded" and len(task["/"]) == 1
        assert annotate(parse_phrases(text, "extended"), TRUTH).constraints == task["/"]


def test_the_sg_reads_an_unseen_plural_as_the_known_noun_it_borrows_from():
    from lpmtool.models.sg import _known_words  # (lpmtool.language.known.read_as_known for the SG)
    from lpmtool.models.sg_features import Semantics

    sem = Semantics()
    sem.properties_, sem.superlatives_ = {"gear": [("label", 1)], "cube": [("label", 2)]}, {}
    read = _known_words(parse_phrases("pick up all the gears", "extended"), sem)
    assert [w for p in read.walk() for w in p.words if w[1] == "NNS"] == [("gear", "NNS")]
    assert read.addresses() == parse_phrases("pick up all the gears", "extended").addresses()
    # the paper's words are never rewritten (the paper-protocol runs read what they read)
    paper = parse_phrases("pick up the cubes", "extended")
    assert _known_words(paper, sem) is paper


def test_stem_partners_and_the_paper_words_kept():
    from lpmtool.language.known import read_as_known, stem_partner

    assert stem_partner("gears", {"gear", "green"}) == "gear"
    assert stem_partner("cans", {"can", "cup"}) == "can"
    assert stem_partner("bottles", {"cup"}) is None
    said = parse_phrases("pick up the cans and put them near the cubes", "extended")
    read = read_as_known(said, {"can", "cube"})
    assert [w for p in read.walk() for w, t in p.words if t == "NNS"] == ["can", "can", "cubes"]


class _LabelSG:
    """A stand-in SG: each NP grounds to the objects whose label its noun says."""

    def ground(self, phrases, world_model, beam_width=None):
        from lpmtool.reference import _leaf_np

        nodes = {}
        for p in phrases.walk():
            if p.type == "NP":
                words = {w for w, _ in _leaf_np(p).words}
                nodes[p.address] = [f"object:{o.id}" for o in world_model.objects if o.get("label") in words]
        return SimpleNamespace(nodes=nodes)


@pytest.mark.parametrize(("answer", "chosen"), [
    ("the second one from the left", ["c2"]), ("the first one from the right", ["c3"]),
    ("the one closest to the cup", ["c3"]), ("the one farthest from the cup", ["c1"]),
])
def test_an_answer_may_be_an_ordinal_or_a_relational_superlative_among_the_candidates(answer, chosen):
    from lpmtool.conversation import Conversation, Question, _Pending

    grounder = SimpleNamespace(grammar="extended", sg=_LabelSG(), beam_width=None)
    result = SimpleNamespace(phrases=parse_phrases("pick up the cube", "extended"), world_model=WM)
    q = Question(1, "which cube: ...?", "the cube", ["c1", "c2", "c3"], ["c1", "c2", "c3"])
    assert Conversation(grounder).choose(answer, _Pending(q, result, None, {}, {}, "/0/2")) == chosen


def test_a_referent_the_conversation_fixed_gets_its_constraint_from_the_parse_when_the_sg_has_none():
    # "put it near the ball" after "pick up the cube closest to the cup": "it" is c3, which the SG's grounding of
    # the copied words ("the cube near the cup") does not cover
    phrases = parse_phrases("put the cube near the cup near the ball", "extended")
    target = min(object_phrases(phrases), key=lambda o: o.depth).address
    ball, cup = (next(o.address for o in object_phrases(phrases) if o.text == t) for t in ("the ball", "the cup"))
    nodes = {target: [], ball: ["object:c5"], cup: ["object:c4"]}
    r = resolve(phrases, nodes, [], WM, fixed={target: ["c3"]})
    assert (r.status, r.constraints) == ("grounded", ["constraint:place(c3,near,c5)"])
    # not fixed: the SG's (empty) root stands, and says so
    assert resolve(phrases, nodes, [], WM).status == "nothing"


def test_a_sentence_without_an_ordinal_is_parsed_without_the_ordinal_rules():
    from lpmtool.language import grammar

    g = grammar("extended")
    small = g.for_tags(frozenset({"VB", "RP", "DT", "NN"}))
    assert len(small.phrase_rules) == len(g.phrase_rules) - 8 and small.lexicon == g.lexicon
    assert g.for_tags(frozenset({"ORD", "SIDE", "DT", "NN"})) is g
    assert g.for_tags(frozenset({"VB"})) is small  # one grammar per set of missing tags, cached
    assert " ".join(parse_canonical("pick up the second cube from the left", "extended").tree.leaves()) == \
        "pick up the cube"
