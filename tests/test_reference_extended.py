"""Reference semantics for the extended grammar's constructions, on hand-built world models and groundings:
pronouns and re-mentions within an instruction, phrases already decided, a put into a region, and a `nothing`
that says why (the nearest miss with its figure)."""

from __future__ import annotations

import pytest

from lpmtool.errors import BadInput
from lpmtool.language import parse_canonical, phrase_tree
from lpmtool.reference import object_phrases, resolve
from lpmtool.symbols import parse_task_symbol
from lpmtool.world_model import PerceivedObject, WorldModel


def _wm(*objs) -> WorldModel:
    return WorldModel(scene_id="hand", configuration=[], objects=[
        PerceivedObject(i, {"color": c, "label": label, "position": p, "region": r}) for i, c, label, p, r in objs])


# two green cubes (left and right), a soccer ball, a red gear 17.5 cm from a bleach cleanser
WM = _wm(("c1", "green", "cube", (0.1, 0.3, 0.02), "left"), ("c2", "green", "cube", (0.1, -0.3, 0.02), "right"),
         ("c3", "white", "soccer_ball", (0.3, 0.0, 0.05), "center"),
         ("c4", "red", "gear", (0.0, 0.0, 0.01), "center"), ("c5", "white", "bleach_cleanser", (0.175, 0.0, 0.1), "center"))


def _parse(text: str):
    c = parse_canonical(text, "extended")
    return phrase_tree(c.tree), c.links


def _addr(phrases, text: str) -> str:
    return next(o.address for o in object_phrases(phrases) if o.text == text)


def test_a_re_mention_means_the_object_just_picked_up():
    phrases, links = _parse("pick up the green cube on your right and put the green cube near the soccer ball")
    first, second = [o.address for o in object_phrases(phrases) if o.text.startswith("the green cube")]
    nodes = {first: ["object:c2"], second: ["object:c1", "object:c2"], _addr(phrases, "the soccer ball"): ["object:c3"]}
    roots = ["constraint:pick(c2)", "constraint:place(c1,near,c3)", "constraint:place(c2,near,c3)"]
    r = resolve(phrases, nodes, roots, WM, links=links)
    assert (r.status, r.constraints) == ("grounded", ["constraint:pick(c2)", "constraint:place(c2,near,c3)"])
    # without the first command the same phrase is a question
    alone, _ = _parse("put the green cube near the soccer ball")
    r = resolve(alone, {_addr(alone, "the green cube"): ["object:c1", "object:c2"],
                        _addr(alone, "the soccer ball"): ["object:c3"]}, roots[1:], WM)
    assert r.status == "ambiguous" and r.candidates == ["c1", "c2"]


def test_a_pronoun_refers_to_its_antecedent_within_the_instruction():
    phrases, links = _parse("pick up the green cube on your right and put it near the soccer ball")
    assert list(links.values()) == ["/0/0/2"]
    copy = next(iter(links))
    # the SG grounded the copy to both cubes: the copy still means what its antecedent means
    nodes = {"/0/0/2": ["object:c2"], copy: ["object:c1", "object:c2"], _addr(phrases, "the soccer ball"): ["object:c3"]}
    r = resolve(phrases, nodes, ["constraint:pick(c2)", "constraint:place(c2,near,c3)", "constraint:place(c1,near,c3)"],
                WM, links=links)
    assert (r.status, r.constraints) == ("grounded", ["constraint:pick(c2)", "constraint:place(c2,near,c3)"])


def test_a_decided_phrase_keeps_its_referent():
    phrases, _ = _parse("pick up the green cube")
    address = _addr(phrases, "the green cube")
    r = resolve(phrases, {address: ["object:c1", "object:c2"]}, ["constraint:pick(c1)", "constraint:pick(c2)"], WM,
                fixed={address: ["c1"]})
    assert (r.status, r.constraints) == ("grounded", ["constraint:pick(c1)"])


@pytest.mark.parametrize("said, relation, region", [("put the soccer ball in the middle", "in", "center"),
                                                    ("put the soccer ball on your left", "on", "left"),
                                                    ("move the soccer ball onto the right", "on", "right")])
def test_a_put_into_a_region_is_a_place_at_the_region(said, relation, region):
    phrases, _ = _parse(said)
    r = resolve(phrases, {_addr(phrases, "the soccer ball"): ["object:c3"]}, [], WM)
    assert (r.status, r.constraints) == ("grounded", [f"constraint:place(c3,{relation},region:{region})"])
    sym = parse_task_symbol(r.constraints[0])
    assert sym.objects == ("c3",) and sym.args[2] == f"region:{region}"


def test_a_region_place_is_never_near_and_says_why():
    phrases, _ = _parse("put the soccer ball near the middle")
    r = resolve(phrases, {_addr(phrases, "the soccer ball"): ["object:c3"]}, [], WM)
    assert r.status == "nothing" and r.constraints == []
    assert "a put's destination must be an object or a region" in r.message
    with pytest.raises(BadInput, match="not 'near'"):
        parse_task_symbol("constraint:place(c3,near,region:left)")


def test_nothing_explains_itself_with_the_nearest_miss():
    phrases, _ = _parse("pick up the red gear near the bleach cleanser")
    whole = _addr(phrases, "the red gear near the bleach cleanser")
    head = phrases.find(whole).children[0].address
    nodes = {whole: [], head: ["object:c4"], _addr(phrases, "the bleach cleanser"): ["object:c5"]}
    r = resolve(phrases, nodes, [], WM)
    assert r.status == "nothing" and r.constraints == []
    assert r.message.endswith("the red gear is 17.5 cm from the bleach cleanser (c5); near means centres within 16 cm")
    assert r.phrase == "the red gear near the bleach cleanser"
