"""h2sl's annotation conventions as constraints on the DCG's assignments (`lpmtool.h2sl.conventions`), and the
context tokens added with them, on the project's own small fixtures."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from lpmtool.dcg.hashing import token
from lpmtool.h2sl import H2slModel, read_corpus, read_example
from lpmtool.h2sl.conventions import constrained_k_best, head_number, joint_tables, partitive_domain
from lpmtool.h2sl.domain import H2slDomain
from lpmtool.language import Phrase
from tests.h2sl_fixtures import write_corpus

FIXTURE = Path(__file__).parent / "fixtures" / "h2sl" / "example_0001.xml"

# a toy space: blocks 0, 1, 2 (object rows 0-2), a hand (row 3), containers over {0, 1}, {0, 1, 2}, {1, 2} and
# the hand, and two constants
KINDS = np.array(["object"] * 4 + ["container"] * 4 + ["number", "index"])
MEMBERS = [(0,), (1,), (2,), (3,), (0, 1), (0, 1, 2), (1, 2), (3,), (), ()]
BLOCKS = frozenset({0, 1, 2})


def _admissible(expressed: set[int], number: str | None, within: np.ndarray | None) -> bool:
    blocks = {i for i in expressed if KINDS[i] == "object" and MEMBERS[i][0] in BLOCKS}
    containers = [i for i in expressed if KINDS[i] == "container" and set(MEMBERS[i]) <= BLOCKS]
    if len(blocks) < 2:
        ok = not containers and (number != "many" or not blocks)
    else:
        ok = len(containers) == 1 and set(MEMBERS[containers[0]]) == blocks and number != "one"
    return ok and (within is None or all(within[b] for b in blocks))


@pytest.mark.parametrize("number,within", [(None, None), ("one", None), ("many", None),
                                           (None, np.array([False, True, True]))])
def test_the_constrained_k_best_are_the_k_most_probable_admissible_assignments(number, within):
    tables = joint_tables(KINDS, MEMBERS, BLOCKS)
    rng = np.random.default_rng(3)
    for _ in range(20):
        z = rng.normal(0, 3, len(KINDS))
        scored = []
        for bits in itertools.product((0, 1), repeat=len(KINDS)):
            on = {i for i, b in enumerate(bits) if b}
            if _admissible(on, number, within):
                logp = sum(-np.logaddexp(0, -z[i]) if i in on else -np.logaddexp(0, z[i]) for i in range(len(z)))
                scored.append((logp, tuple(sorted(on))))
        scored.sort(key=lambda s: -s[0])
        got = constrained_k_best(tables, z, 4, number, within)
        assert [e for _, e in got] == [e for _, e in scored[:4]]
        assert np.allclose([s for s, _ in got], [s for s, _ in scored[:4]])


def _np(words: list[tuple[str, str]], *children: Phrase, kind: str = "NP") -> Phrase:
    return Phrase(type=kind, address="/", words=words, children=list(children))


def test_the_head_nouns_number_is_its_last_nouns_or_its_first_noun_phrases():
    collective = {"row", "column", "group"}.__contains__
    block = _np([("the", "DT"), ("farthest", "JJS"), ("block", "NN")])
    assert head_number(block, collective) == "one"
    assert head_number(_np([("three", "CD"), ("blocks", "NNS")]), collective) == "many"
    assert head_number(_np([("the", "DT"), ("row", "NN")]), collective) == "many"  # a set
    row = _np([], _np([("the", "DT"), ("row", "NN")]), _np([("of", "IN")], kind="PP"))
    assert head_number(_np([], block, _np([("in", "IN")], row, kind="PP")), collective) == "one"
    assert head_number(_np([("of", "IN")], kind="PP"), collective) is None


def test_the_partitive_domain_is_the_set_a_prepositional_child_names():
    ex = read_example(FIXTURE)
    space = H2slDomain().space((ex.world, ex.types))
    pp, np_ = Phrase(type="PP", address="/1"), Phrase(type="NP", address="/0")
    pair = space.indices(["container:row{b2,b3}", "object:b2", "object:b3"])
    order = [space.extra["members"][r][0] for r in space.extra["joint"]["block_rows"].tolist()]
    within = partitive_domain(space, [(np_, space.indices(["object:b1"])), (pp, pair)])
    assert [ex.world.objects[i].id for i, w in zip(order, within, strict=True) if w] == ["b2", "b3"]
    assert partitive_domain(space, [(np_, pair)]) is None  # a noun phrase's set is no domain
    assert partitive_domain(space, [(pp, space.indices(["spatial_relation:left"]))]) is None


def _convention_holds(space, names: list[str]) -> bool:
    blocks = {n[7:] for n in names if n.startswith("object:b")}
    sets = [set(n[n.index("{") + 1:-1].split(",")) for n in names if n.startswith("container:") and "{b" in n]
    return sets == ([blocks] if len(blocks) >= 2 else [])


def test_every_phrase_of_an_inference_keeps_the_container_convention(tmp_path):
    examples = read_corpus(write_corpus(tmp_path, n_worlds=2, seed=2)[0].parent)
    model = H2slModel().fit(examples[:6])
    for e in examples[6:]:
        inference = model.ground(e)
        assert all(_convention_holds(model._space(e), names) for names in inference.nodes.values())


def test_the_engine_takes_the_assignments_the_domain_admits(tmp_path, monkeypatch):
    examples = read_corpus(write_corpus(tmp_path, n_worlds=2, seed=2)[0].parent)
    model = H2slModel(nonempty_root=False).fit(examples[:6])
    e = examples[6]
    assert any(model.ground(e).nodes.values())
    # a domain that admits the empty assignment only: every phrase grounds to nothing
    monkeypatch.setattr(H2slDomain, "constrain_assignments",
                        lambda self, space, phrase, children, log_odds, best: [[(0.0, ())] for _ in best])
    assert not any(model.ground(e).nodes.values())


def test_an_ordinal_without_a_direction_counts_from_the_robot():
    ex = read_example(FIXTURE)  # b1, b2, b3 at x = 1.0, y = 0.4, 0.1, -0.2: b2 is the nearest to the robot
    domain = H2slDomain()
    space = domain.space((ex.world, ex.types))
    first = space.indices(["object_property:block,na,1", "index:1", "spatial_relation:na"])
    phrase = _np([], _np([("the", "DT"), ("first", "JJ"), ("block", "NN")]))
    out = domain.context_tokens(space, phrase, [(phrase.children[0], first)], None)
    assert [space.names[i] for i in np.flatnonzero(out[:, 2] == np.uint64(token("ctx:rank:near")))] == ["object:b2"]
    # with a direction said, that direction orders: the first from the left is b1
    left = space.indices(["object_property:block,na,1", "index:1", "spatial_relation:left"])
    out = domain.context_tokens(space, phrase, [(phrase.children[0], left)], None)
    assert [space.names[i] for i in np.flatnonzero(out[:, 2] == np.uint64(token("ctx:rank:left")))] == ["object:b1"]
    assert not (out[:, 2] == np.uint64(token("ctx:rank:near"))).any()
    # an index alone (no object property: "three blocks" carries index 1 too) orders nothing
    out = domain.context_tokens(space, phrase, [(phrase.children[0], space.indices(["index:1"]))], None)
    assert not out[:, 1].any()


def test_a_number_the_words_say_against_the_containers_sizes_and_the_worlds_blocks():
    ex = read_example(FIXTURE)  # three blocks
    domain = H2slDomain()
    space = domain.space((ex.world, ex.types))

    def column(numeral: str) -> dict[str, int]:
        out = domain.context_tokens(space, _np([(numeral, "CD"), ("blocks", "NNS")]), [], None)
        return {space.names[i]: int(out[i, 9]) for i in np.flatnonzero(out[:, 9])}

    three, two = column("three"), column("two")
    assert three["object:b1"] == token("ctx:all_count_said") and two["object:b1"] == token("ctx:all_count_other")
    assert three["container:group{b1,b2,b3}"] == two["container:group{b2,b3}"] == token("ctx:size_said")
    assert three["container:group{b2,b3}"] == token("ctx:size_other")
    assert "object:table" not in three  # (the blocks only)
    assert column("the") == {}  # no number said


def test_a_combination_whose_k_best_keep_the_conventions_keeps_them_and_the_others_are_searched():
    from types import SimpleNamespace

    from lpmtool.h2sl.conventions import admissible, constrained

    tables = joint_tables(KINDS, MEMBERS, BLOCKS)
    space = SimpleNamespace(extra={"joint": tables})
    assert admissible(tables, (0, 1, 4, 8)) and admissible(tables, (2, 3, 9)) and admissible(tables, ())
    assert not admissible(tables, (0, 1)) and not admissible(tables, (0, 1, 2, 4)) and not admissible(tables, (0, 5))
    assert not admissible(tables, (0, 1, 4), "one") and not admissible(tables, (0,), "many")
    assert not admissible(tables, (0, 1, 4), within=np.array([False, True, True]))
    z = np.array([[4.0, 3.0, -2.0, 1.0, -1.0, -5.0, -6.0, 2.0, 0.5, -3.0]] * 2)
    kept = [(0.0, (3, 7, 8)), (-0.5, (3, 7))]  # (any scores: kept as given)
    broken = [(0.0, (0, 1, 3, 7, 8))]  # two blocks without their container
    out = constrained(space, z, [kept, broken])
    assert out[0] is kept
    assert out[1] == constrained_k_best(tables, z[1], 1) and out[1][0][1] == (0, 1, 3, 4, 7, 8)
