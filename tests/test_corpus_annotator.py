"""The gold annotator against examples checked by hand on the fixture table (tests/corpus_fixtures.py).

The fixture, in the robot's frame (+x away from the robot, +y the robot's left):
o1 blue gear (0.10, 0.40) left · o2 blue cube (-0.15, 0.30) left · o3 red ball (0.15, 0.30) left ·
o4 crackers box (0.05, 0.00) center · o5 green cup (0.05, -0.12) center · o6 small blue gear (-0.20, 0.05) center ·
o7 big red cube (0.15, -0.30) right · o8 yellow cube (-0.15, -0.40) right · o9 soccer ball (0.25, -0.35) right.
"""

from __future__ import annotations

import pytest
from corpus_fixtures import FIXTURE

from lpmtool.corpus.annotator import annotate, reduce_symbols
from lpmtool.corpus.meaning import interpret
from lpmtool.corpus.resolve import Unresolved, views_of
from lpmtool.corpus.sufficiency import perceive, redundant, sufficient
from lpmtool.errors import BadInput
from lpmtool.language import parse_phrases

# text -> (root Γ^P, root constraints), each worked out by hand from the guide and the fixture, in the paper's
# 124-symbol space (nouns are geometry classes there).
HAND_CHECKED = {
    # the paper's "pick up the ball" form: one root symbol, the pose conditioned on the identifying geometry
    "pick up the red ball": (["gd:sphere|cd:red", "pd:6dof|cd:red"], ["constraint:pick(o3)"]),
    "pick up the soccer ball": (["pd:6dof|ld:soccer_ball"], ["constraint:pick(o9)"]),
    # leftmost = largest y among blue cylinders (o1 y=0.40, o6 y=0.05)
    "pick up the leftmost blue gear": (["gd:cylinder|cd:blue", "pd:6dof|cd:blue"], ["constraint:pick(o1)"]),
    "pick up the rightmost blue gear": (["gd:cylinder|cd:blue", "pd:6dof|cd:blue"], ["constraint:pick(o6)"]),
    # smallest box volume among cylinders: o6 (0.7-scaled gear)
    "pick up the smallest gear": (["bd:oriented", "pd:6dof|gd:cylinder"], ["constraint:pick(o6)"]),
    "pick up the crackers box": (["pd:6dof|ld:crackers_box"], ["constraint:pick(o4)"]),
    "pick up the cheezit box": (["pd:6dof|ld:crackers_box"], ["constraint:pick(o4)"]),
    # red objects: ball 2.2e-4, cube 3.4e-4, crackers box 2.0e-3 m^3
    "pick up the biggest red object": (["bd:oriented", "pd:6dof|cd:red"], ["constraint:pick(o4)"]),
    "pick up the blue cube": (["gd:cuboid|cd:blue", "pd:6dof|cd:blue"], ["constraint:pick(o2)"]),
    # cuboids on the left third (y > 1/6): only o2
    "pick up the cube on your left": (["rd:left", "pd:6dof|gd:cuboid"], ["constraint:pick(o2)"]),
    "pick up the blue gear in the middle": (["rd:center", "gd:cylinder|cd:blue", "pd:6dof|cd:blue"],
                                            ["constraint:pick(o6)"]),
    "pick up all the blue objects": (["pd:6dof|cd:blue"],
                                     ["constraint:pick(o1)", "constraint:pick(o2)", "constraint:pick(o6)"]),
    # nouns are classes: the crackers box is one of "the cubes"
    "pick up all the cubes": (["pd:6dof|gd:cuboid"], ["constraint:pick(o2)", "constraint:pick(o4)",
                                                      "constraint:pick(o7)", "constraint:pick(o8)"]),
    "pick up all the objects on your left": (["rd:left", "pd:6dof"], ["constraint:pick(o1)", "constraint:pick(o2)",
                                                                     "constraint:pick(o3)"]),
    # nearest = smallest x: o6 at x=-0.20
    "pick up the nearest object": (["pd:6dof"], ["constraint:pick(o6)"]),
    "pick up the farthest cube": (["pd:6dof|gd:cuboid"], ["constraint:pick(o7)"]),
    "put the yellow cube near the green cup": (
        ["gd:cylinder|cd:green", "gd:cuboid|cd:yellow", "pd:3dof|cd:green", "pd:6dof|cd:yellow"],
        ["constraint:place(o8,near,o5)"]),
    "put the red ball in the green cup": (
        ["gd:sphere|cd:red", "gd:cylinder|cd:green", "pd:3dof|cd:green", "pd:6dof|cd:red"],
        ["constraint:place(o3,in,o5)"]),
    "pick up the blue cube and put the blue cube near the crackers box": (
        ["gd:cuboid|cd:blue", "pd:6dof|cd:blue", "pd:3dof|ld:crackers_box"],
        ["constraint:pick(o2)", "constraint:place(o2,near,o4)"]),
    # cylinders within 0.16 m of the crackers box: only the cup (0.12 m); o6 is 0.25 m away
    "pick up the cup near the crackers box": (["pd:6dof|gd:cylinder", "pd:3dof|ld:crackers_box"],
                                              ["constraint:pick(o5)"]),
    # the geometry detector runs everywhere (condition of pd:6dof|gd:cuboid) and the green objects are in Υ*
    # (pd:3dof|cd:green): the joint gd:cylinder|cd:green of "the green cup" is redundant at the root (rule 3)
    "pick up the cube that is near the green cup": (["pd:3dof|cd:green", "pd:6dof|gd:cuboid"],
                                                    ["constraint:pick(o4)"]),
    # 7 root symbols: the top of the paper's range
    "pick up the green cup and put the blue gear that is near the red ball near the crackers box": (
        ["gd:sphere|cd:red", "gd:cylinder|cd:green", "gd:cylinder|cd:blue", "pd:3dof|cd:red", "pd:6dof|cd:green",
         "pd:6dof|cd:blue", "pd:3dof|ld:crackers_box"],
        ["constraint:pick(o5)", "constraint:place(o1,near,o4)"]),
    "pick up the yellow cube and pick up the soccer ball": (
        ["gd:cuboid|cd:yellow", "pd:6dof|cd:yellow", "pd:6dof|ld:soccer_ball"],
        ["constraint:pick(o8)", "constraint:pick(o9)"]),
}


# The full 160-symbol space: nouns name their kinds ("cup" a cup, "cube" a cube, "gear" a gear, "box" a boxed
# product, "ball" any ball).
HAND_CHECKED_FULL = {
    "pick up the leftmost blue gear": (["ld:gear|cd:blue", "pd:6dof|cd:blue"], ["constraint:pick(o1)"]),
    "pick up the smallest gear": (["bd:oriented", "pd:6dof|ld:gear"], ["constraint:pick(o6)"]),
    # a crackers box is a red cuboid but not a cube: "the red cube" is the big red cube alone
    "pick up the red cube": (["ld:cube|cd:red", "pd:6dof|cd:red"], ["constraint:pick(o7)"]),
    "pick up all the cubes": (["pd:6dof|ld:cube"], ["constraint:pick(o2)", "constraint:pick(o7)",
                                                    "constraint:pick(o8)"]),
    "pick up the box": (["pd:6dof|ld:crackers_box", "pd:6dof|ld:pudding_box"], ["constraint:pick(o4)"]),
    # "ball" is any ball: the soccer ball too
    "pick up all the balls": (["pd:6dof|gd:sphere"], ["constraint:pick(o3)", "constraint:pick(o9)"]),
    "put the red ball in the green cup": (
        ["gd:sphere|cd:red", "ld:cup|cd:green", "pd:3dof|cd:green", "pd:6dof|cd:red"],
        ["constraint:place(o3,in,o5)"]),
    "pick up the cube on your left": (["rd:left", "pd:6dof|ld:cube"], ["constraint:pick(o2)"]),
    # a region inside a relative clause means the same as without "that is"
    "pick up the cube that is on your left": (["rd:left", "pd:6dof|ld:cube"], ["constraint:pick(o2)"]),
    "pick up the cup near the crackers box": (["pd:3dof|ld:crackers_box", "pd:6dof|ld:cup"],
                                              ["constraint:pick(o5)"]),
}


@pytest.mark.parametrize("space, text", [("paper", t) for t in HAND_CHECKED] + [("full", t) for t in HAND_CHECKED_FULL])
def test_hand_checked_examples(space, text):
    root, constraints = (HAND_CHECKED if space == "paper" else HAND_CHECKED_FULL)[text]
    a = annotate(text, FIXTURE, space)
    assert a.root_perceptual == root
    assert a.constraints == constraints
    assert a.task["/"] == constraints


@pytest.mark.parametrize("space, text", [("paper", t) for t in HAND_CHECKED] + [("full", t) for t in HAND_CHECKED_FULL])
def test_root_perception_is_sufficient_and_minimal(space, text):
    views = views_of(FIXTURE, space)
    actions = interpret(parse_phrases(text), space)["/"]
    root = annotate(text, FIXTURE, space).root_perceptual
    ok, why = sufficient(actions, views, root)
    assert ok, why
    assert redundant(actions, views, root) == []


@pytest.mark.parametrize("text,why", [
    ("pick up the gear", "ambiguous: it matches o1, o6"),
    ("pick up the white cup", "matches no object"),
    ("pick up the gear near the soccer ball", "matches no object"),
])
def test_full_space_references(text, why):
    with pytest.raises(Unresolved, match=why):
        annotate(text, FIXTURE)


@pytest.mark.parametrize("text,why", [
    ("pick up the ball", "ambiguous: it matches o3, o9"),          # a soccer ball is a sphere too
    ("pick up the red cube", "ambiguous: it matches o4, o7"),       # and a crackers box a cuboid
    ("pick up the blue gear", "ambiguous"),
    ("pick up the white cube", "matches no object"),
    ("pick up the gear near the soccer ball", "matches no object"),
])
def test_ambiguous_or_empty_references_are_refused(text, why):
    with pytest.raises(Unresolved, match=why):
        annotate(text, FIXTURE, "paper")


@pytest.mark.parametrize("space, text", [("paper", "pick up the box"), ("full", "put the blue cube on your left"),
                                         ("full", "put up the ball"), ("full", "pick up the ball near your left"),
                                         ("full", "pick up all cubes")])
def test_phrases_outside_the_guide_are_bad_input(space, text):
    with pytest.raises(BadInput, match="gives no meaning"):
        annotate(text, FIXTURE, space)


def test_every_node_is_annotated_in_both_spaces():
    text = "pick up the green cup and put the blue gear that is near the red ball near the crackers box"
    a = annotate(text, FIXTURE)
    addresses = parse_phrases(text).addresses()
    assert list(a.perceptual) == addresses and list(a.task) == addresses


def test_node_maps_of_a_relational_np():
    a = annotate("pick up the cup near the crackers box", FIXTURE, "paper")
    assert a.task == {
        "/": ["constraint:pick(o5)"], "/0": ["constraint:pick(o5)"], "/0/1": [],
        "/0/2": ["object:o5"],
        "/0/2/0": ["object:o1", "object:o5", "object:o6"],   # the inner NP: every cylinder
        "/0/2/1": ["object:o4", "relation:near"], "/0/2/1/1": ["object:o4"],
    }
    assert a.perceptual == {
        "/": ["pd:6dof|gd:cylinder", "pd:3dof|ld:crackers_box"],
        "/0": ["pd:6dof|gd:cylinder", "pd:3dof|ld:crackers_box"], "/0/1": [],
        "/0/2": ["pd:3dof|gd:cylinder", "pd:3dof|ld:crackers_box"],
        "/0/2/0": ["gd:cylinder"],
        "/0/2/1": ["pd:3dof|ld:crackers_box"], "/0/2/1/1": ["ld:crackers_box"],
    }


def test_per_node_perception_of_a_superlative():
    a = annotate("pick up the leftmost blue gear", FIXTURE, "paper")
    assert a.perceptual["/0/2"] == ["gd:cylinder|cd:blue", "pd:3dof|cd:blue"]   # positions of every blue object
    assert a.perceptual["/0/1"] == []


def test_region_nodes_ground_to_regions():
    a = annotate("pick up the cube on your left", FIXTURE)
    assert a.task["/0/2/1"] == ["region:left", "relation:on"]
    assert a.task["/0/2/1/1"] == ["region:left"]
    assert a.perceptual["/0/2/1/1"] == ["rd:left"]


def test_perception_does_not_depend_on_the_scene():
    shifted = [o.__class__(**{**o.__dict__, "position": (o.position[0], -o.position[1], o.position[2])})
               for o in FIXTURE]
    left = annotate("pick up the leftmost blue gear", FIXTURE)
    right = annotate("pick up the leftmost blue gear", shifted)
    assert left.perceptual == right.perceptual
    assert left.constraints == ["constraint:pick(o1)"] and right.constraints == ["constraint:pick(o6)"]


def test_reduction_rules():
    assert reduce_symbols(["gd:sphere", "pd:6dof|gd:sphere"]) == ["pd:6dof|gd:sphere"]
    assert reduce_symbols(["pd:3dof|cd:red", "pd:6dof|cd:red", "cd:red"]) == ["pd:6dof|cd:red"]
    # a joint expression does not make the colour detector redundant: its positives are fewer
    assert reduce_symbols(["cd:blue", "gd:cuboid|cd:blue"]) == ["cd:blue", "gd:cuboid|cd:blue"]
    # ... unless geometry runs everywhere anyway and the blue objects are positives of a blue pose
    assert reduce_symbols(["gd:cuboid|cd:blue", "pd:6dof|cd:blue", "pd:3dof|gd:sphere"]) == [
        "pd:6dof|cd:blue", "pd:3dof|gd:sphere"]


def test_simulated_perception_follows_the_contract():
    views = views_of(FIXTURE)
    seen = {v.id: v for v in perceive(views, ["gd:cylinder|cd:blue"])}
    assert sorted(seen) == ["o1", "o6"]                  # positives: blue and cylinder
    assert seen["o1"].color == "blue" and seen["o1"].geometry == "cylinder" and seen["o1"].position is None
    seen = {v.id: v for v in perceive(views, ["pd:6dof|cd:blue"])}
    assert sorted(seen) == ["o1", "o2", "o6"] and seen["o2"].pose6 and seen["o2"].geometry is None
    assert len(perceive(views, ["bd:non_oriented"])) == len(views)


def test_the_guide_examples_are_what_the_annotator_says():
    """Every row of GUIDE.md's "root Γ^P" example table is the annotator's root list (as a set)."""
    import re

    from lpmtool.corpus.annotator import perceptual_nodes
    from lpmtool.paths import project_root

    guide = (project_root() / "corpus" / "GUIDE.md").read_text()
    table = guide.split("| instruction | root Γ^P |", 1)[1].split("\n\n", 1)[0]
    rows = [r for r in table.splitlines() if r.startswith("| ") and not r.startswith("|---")]
    assert len(rows) >= 9
    for row in rows:
        text, symbols = [c.strip() for c in row.strip("|").split("|", 1)]
        expected = set(re.findall(r"`([^`]+)`", symbols.replace("\\|", "|")))
        assert set(perceptual_nodes(parse_phrases(text))["/"]) == expected, text
