"""lpmtool.h2sl: the reader of h2sl's XML, its symbol space, the model and `lpmtool h2sl eval` (small fixtures)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lpmtool.cli import main
from lpmtool.h2sl import H2slFormatError, H2slModel, cross_validate, read_corpus, read_example, world_folds
from lpmtool.h2sl.symbols import geometry, world_space
from tests.h2sl_fixtures import write_corpus

FIXTURE = Path(__file__).parent / "fixtures" / "h2sl" / "example_0001.xml"


def test_reader_builds_the_tree_in_word_order_the_world_and_the_gold_sets():
    ex = read_example(FIXTURE)
    assert ex.instruction == "the second block from the left"
    # the XML lists the PP first and its words out of order: children and words follow `order`
    assert ex.tree.text == "the second block from the left"
    assert [c.type for c in ex.tree.children] == ["NP", "PP"]
    assert ex.tree.children[1].words == [("from", "IN")]
    assert ex.tree.children[1].children[0].words == [("the", "DT"), ("left", "NN")]
    assert ex.tree.addresses() == ["/", "/0", "/1", "/1/1"]
    assert ex.gold["/"] == ["object:b2"]
    assert ex.gold["/0"] == ["index:2", "object:b2", "object_property:block,na,2", "object_type:block"]
    assert ex.gold["/1/1"] == ["spatial_relation:left"]
    assert [o.id for o in ex.world.objects][:3] == ["robot-left_hand", "robot-right_hand", "b1"]
    assert ex.world.object("b3").properties["position"] == [1.0, -0.2, 0.74]
    assert ex.types["table"] == "table"


def test_containers_are_sets_of_objects_whatever_the_order_written(tmp_path):
    text = FIXTURE.read_text().replace(
        '<object id="b2"/>\n    </grounding_set>',
        '<container container_type="row" object_ids="b3,b1,b2"/>\n    </grounding_set>', 1)
    (tmp_path / "example_0001.xml").write_text(text)
    assert read_example(tmp_path / "example_0001.xml").gold["/"] == ["container:row{b1,b2,b3}"]


@pytest.mark.parametrize(("edit", "message"), [
    (('position="1.0,0.1,0.74"', 'position="1.0,0.1"'), "world/object[3][@id=b2]/position: expected 3"),
    (('<index value="2"/>', '<index/>'), "NP/NP/grounding_set/index: missing attribute 'value'"),
    (('<index value="2"/>', '<colour value="2"/>'), "NP/NP/grounding_set: unknown grounding <colour>"),
    (('<JJ text="second" order="1"/>', '<JJ text="second"/>'), "NP/NP/JJ: word 'second' has no integer order"),
    (("</root>", ""), "xml: no element found"),
])
def test_a_bad_file_names_the_file_the_element_and_what_is_wrong(tmp_path, capsys, edit, message):
    bad = tmp_path / "example_0001.xml"
    bad.write_text(FIXTURE.read_text().replace(*edit))
    with pytest.raises(H2slFormatError) as err:
        read_example(bad)
    assert str(err.value).startswith(f"{bad}: {message}")
    assert main(["h2sl", "eval", str(tmp_path), "--folds", "2"]) == 2
    out = capsys.readouterr()
    assert out.out == "" and len(out.err.strip().splitlines()) == 1 and message in out.err


def test_an_entity_expansion_is_refused(tmp_path):
    bomb = tmp_path / "example_0001.xml"
    bomb.write_text('<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaa">]><root>&a;</root>')
    with pytest.raises(H2slFormatError, match="xml: refused"):
        read_example(bomb)


def test_the_space_holds_the_extreme_sets_and_left_is_the_larger_y():
    ex = read_example(FIXTURE)
    geo = geometry(ex.world, ex.types)
    ids = np.array(geo.ids)
    assert ids[geo.order(geo.blocks, "left")].tolist() == ["b1", "b2", "b3"]
    assert ids[geo.order(geo.blocks, "right")].tolist() == ["b3", "b2", "b1"]
    assert ids[geo.order(geo.blocks, "center")][0] == "b2"
    names = set(world_space(ex.world, ex.types).names)
    for gold in ex.gold.values():
        assert set(gold) <= names
    assert {"container:row{b1,b2,b3}", "container:group{b2,b3}", "container:column{b1,b2}",
            "container:group{robot-left_hand,robot-right_hand}"} <= names
    # near/far is the distance from the robot (at the origin): b2 (1.0, 0.1) is the nearest, b1 and b3 farther
    assert ids[geo.order(geo.blocks, "near")][0] == "b2"
    assert "container:group{b1,b3}" in names


def test_folds_keep_each_world_in_one_fold(tmp_path):
    examples = read_corpus(write_corpus(tmp_path, n_worlds=5)[0].parent)
    folds = world_folds(examples, 3)
    for w in {e.world_key for e in examples}:
        assert len({f for e, f in zip(examples, folds, strict=True) if e.world_key == w}) == 1
    assert sorted(set(folds)) == [0, 1, 2]
    with pytest.raises(Exception, match="--folds: 9 folds need 2 to 5"):
        world_folds(examples, 9)


def test_the_model_grounds_held_out_worlds(tmp_path):
    """Trained on three worlds, tested on a fourth (never seen): ordinals, numbers on a side and rows."""
    examples = read_corpus(write_corpus(tmp_path, n_worlds=4, seed=3)[0].parent)
    held_out = examples[-6:]
    assert {e.world_key for e in held_out}.isdisjoint({e.world_key for e in examples[:-6]})
    model = H2slModel().fit(examples[:-6])
    roots = [set(model.ground(e).root) == set(e.root) for e in held_out]
    assert all(roots), [e.instruction for e, ok in zip(held_out, roots, strict=True) if not ok]
    inf = model.ground(held_out[0])
    assert set(inf.nodes) == set(held_out[0].gold)


def test_eval_json_reports_the_documented_keys_and_is_deterministic(tmp_path, capsys):
    write_corpus(tmp_path, n_worlds=4, seed=1)
    assert main(["h2sl", "eval", str(tmp_path), "--folds", "2", "--json"]) == 0
    out = capsys.readouterr()
    first = json.loads(out.out)
    assert {"root_accuracy", "complete_accuracy", "per_phrase_ms", "n", "folds"} <= set(first)
    assert first["n"] == 24 and first["folds"] == 2 and 0 < first["per_phrase_ms"] < 1000
    assert "fold 2/2" in out.err
    again = cross_validate(read_corpus(tmp_path), folds=2).summary()
    assert (again["root_accuracy"], again["complete_accuracy"]) == (first["root_accuracy"],
                                                                    first["complete_accuracy"])


def test_the_seed_lexicon_gives_numerals_never_seen_in_training(tmp_path):
    """'three blocks on the right' held out, with 'three' never in training: the seed lexicon says it is 3."""
    examples = read_corpus(write_corpus(tmp_path, n_worlds=5, seed=5)[0].parent)
    train = [e for e in examples[:-6] if "three" not in e.instruction]
    test = [e for e in examples[-6:] if e.instruction == "three blocks on the right"]
    assert not any("three" in e.instruction for e in train)
    seeded = H2slModel().fit(train)
    assert set(seeded.ground(test[0]).root) == set(test[0].root)
    assert set(seeded.ground(test[0]).nodes["/0"]) >= {"number:3", "abstract_container:block,3,1,na"}
    unseeded = H2slModel(seed_lexicon=False).fit(train)
    assert "number:3" not in unseeded.ground(test[0]).nodes["/0"]


def test_an_empty_root_takes_its_most_likely_candidate(tmp_path):
    examples = read_corpus(write_corpus(tmp_path, n_worlds=2, seed=2)[0].parent)
    model = H2slModel(nonempty_root=False).fit(examples[:6])
    e = examples[6]
    plain = model.ground(e)
    model.nonempty_root = True
    ruled = model.ground(e)
    if plain.root:
        assert ruled.root == plain.root  # the rule changes nothing but an empty root
    else:
        assert len(ruled.root) == 1
    assert {a: v for a, v in ruled.nodes.items() if a != "/"} == {a: v for a, v in plain.nodes.items() if a != "/"}


def test_context_tokens_rank_an_ordinal_within_a_childs_container_or_every_block():
    from lpmtool.dcg.hashing import token
    from lpmtool.h2sl.domain import H2slDomain

    ex = read_example(FIXTURE)
    domain = H2slDomain()
    space = domain.space((ex.world, ex.types))
    rank_all, rank_child = np.uint64(token("ctx:rank@all")), np.uint64(token("ctx:rank@child"))
    ordinal = space.indices(["index:2", "spatial_relation:left"])
    out = domain.context_tokens(space, ex.tree, [(ex.tree.children[0], ordinal)], None)
    ranked = [space.names[i] for i in np.flatnonzero(out[:, 1] == rank_all)]
    assert ranked == ["object:b2"]  # b1, b2, b3 from the left: the second
    # within a child's container {b2, b3}: the second from the left is b3
    container = space.indices(["container:group{b2,b3}"])
    out = domain.context_tokens(space, ex.tree, [(ex.tree.children[0], ordinal),
                                                 (ex.tree.children[1], container)], None)
    assert [space.names[i] for i in np.flatnonzero(out[:, 1] == rank_child)] == ["object:b3"]
    top = np.uint64(token("ctx:c_topn@all"))
    two_right = space.indices(["number:2", "spatial_relation:right"])
    out = domain.context_tokens(space, ex.tree, [(ex.tree.children[0], two_right)], None)
    assert {space.names[i] for i in np.flatnonzero(out[:, 3] == top)} == {
        f"container:{t}{{b2,b3}}" for t in ("row", "column", "group")}


def test_the_h2sl_modules_never_import_textual():
    import subprocess
    import sys

    code = ("import sys, lpmtool.h2sl, lpmtool.commands.h2sl, lpmtool.h2sl.words\n"
            "print('textual' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         cwd=Path(__file__).parent.parent)
    assert out.stdout.strip() == "False", out.stderr


def test_eval_of_a_single_world_is_one_line_and_exit_2(tmp_path, capsys):
    (tmp_path / "example_0001.xml").write_text(FIXTURE.read_text())
    assert main(["h2sl", "eval", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "needs examples of at least 2 worlds, found 1" in err


@pytest.mark.parametrize(("options", "message"), [
    (["--beam", "0"], "--beam 0: must be 1 to 64"),
    (["--beam", "65"], "--beam 65: must be 1 to 64"),
    (["--beam", "-3"], "--beam -3: must be 1 to 64"),
    (["--seed", "-1"], "--seed -1: must be 0 to 4294967295"),
    (["--seed", str(2**32)], f"--seed {2**32}: must be 0 to 4294967295"),
])
def test_unbounded_options_are_one_line_and_exit_2_before_any_training(tmp_path, capsys, options, message):
    write_corpus(tmp_path, n_worlds=2, seed=1)
    assert main(["h2sl", "eval", str(tmp_path), "--folds", "2", *options]) == 2
    out = capsys.readouterr()
    assert out.out == ""
    assert out.err.strip().splitlines() == [f"lpmtool: error: {message} (h2sl's default is 4)"
                                            if "beam" in message else f"lpmtool: error: {message}"]
    assert "fold 1/2" not in out.err  # refused before the corpus is read or a fold trained


def test_lines_are_the_rows_and_columns_the_blocks_stand_in_with_the_runs_at_their_ends():
    from lpmtool.h2sl.symbols import WorldGeometry, clusters, line_runs, lines

    # a row of four at x = 1.0 (y from -0.4 to 0.2) and a column of three at y = 0.7 (x from 0.6 to 1.0); the
    # row's left end (1.0, 0.2) and the column's far end (1.0, 0.7) are 0.5 apart: two lines, not one
    xy = np.array([[1.0, -0.4], [1.02, -0.2], [0.98, 0.0], [1.0, 0.2], [0.6, 0.7], [0.8, 0.72], [1.0, 0.69],
                   [0.2, 0.9]])
    geo = WorldGeometry(ids=[f"b{i}" for i in range(7)] + ["hand"], xy=xy, blocks=np.arange(7),
                        hands=np.array([7]))
    assert lines(geo) == {(0, 1, 2, 3): "row", (4, 5, 6): "column"}
    # its groups: the row and the column, and the hand is no block
    assert clusters(geo) == [(0, 1, 2, 3), (4, 5, 6)]
    # the column's runs: its two nearest to the robot (smallest x) and its two farthest
    assert sorted(line_runs(geo, (4, 5, 6), "column")) == [(4, 5), (5, 6)]
    assert sorted(line_runs(geo, (0, 1, 2, 3), "row")) == [(0, 1), (0, 1, 2), (1, 2, 3), (2, 3)]


def _fixture_in_a_row(directory: Path):
    """The fixture with its blocks moved 0.2 m apart (b1, b2, b3 at x = 1.0, y = 0.3, 0.1, -0.1): one row."""
    closer = directory / "example_0001.xml"
    closer.write_text(FIXTURE.read_text().replace('position="1.0,0.4,0.74"', 'position="1.0,0.3,0.74"')
                      .replace('position="1.0,-0.2,0.74"', 'position="1.0,-0.1,0.74"'))
    return read_example(closer)


def _fixture_spread(directory: Path):
    """The fixture with its blocks 0.45 m apart (b1, b2, b3 at x = 1.0, y = 0.55, 0.1, -0.35): beyond LINE_STEP."""
    spread = directory / "spread" / "example_0001.xml"
    spread.parent.mkdir()
    spread.write_text(FIXTURE.read_text().replace('position="1.0,0.4,0.74"', 'position="1.0,0.55,0.74"')
                      .replace('position="1.0,-0.2,0.74"', 'position="1.0,-0.35,0.74"'))
    return read_example(spread)


def test_a_row_of_spaced_blocks_is_a_line():
    """Blocks 0.3 m apart at one distance from the robot (the fixture's b1, b2, b3) are a row: a long row spread
    across a table leaves wide gaps between neighbours; a group needs them closer."""
    from lpmtool.h2sl.symbols import GROUP_STEP, LINE_STEP, WorldGeometry, clusters, geometry, lines

    ex = read_example(FIXTURE)
    geo = geometry(ex.world, ex.types)
    b = tuple(sorted(geo.ids.index(i) for i in ("b1", "b2", "b3")))
    assert lines(geo) == {b: "row"}
    # spacings clear of both thresholds (the fixture's 0.3 m sits on GROUP_STEP, where rounding decides)
    for step, grouped in (((GROUP_STEP + LINE_STEP) / 2, False), (GROUP_STEP - 0.05, True)):
        xy = np.array([[1.0, step], [1.0, 0.0], [1.0, -step]])
        spaced = WorldGeometry(ids=["b1", "b2", "b3"], xy=xy, blocks=np.arange(3), hands=np.zeros(0, int))
        assert lines(spaced) == {(0, 1, 2): "row"}
        assert clusters(spaced) == ([(0, 1, 2)] if grouped else []), step
    space = world_space(ex.world, ex.types)
    line_of = dict(zip(space.names, space.attributes["line"], strict=True))
    assert line_of["container:row{b1,b2,b3}"] == "line:row,yes"


def test_the_space_holds_a_run_of_a_line_no_extreme_set_gives(tmp_path):
    """'the two nearest blocks in the column': a column at one side of the world, its two nearest blocks are
    neither the two nearest of the world nor the two most to one side."""
    from lpmtool.h2sl.symbols import WorldGeometry, candidate_sets

    xy = np.array([[0.6, -0.8], [0.8, -0.8], [1.0, -0.8], [1.2, -0.8], [0.5, 0.0], [0.55, 0.3], [1.0, 0.5]])
    geo = WorldGeometry(ids=[f"b{i}" for i in range(7)], xy=xy, blocks=np.arange(7), hands=np.zeros(0, int))
    sets = candidate_sets(geo)
    assert (0, 1) in sets and (2, 3) in sets and (0, 1, 2, 3) in sets
    ex = _fixture_spread(tmp_path)  # b1, b2, b3 at x = 1.0, y = 0.55, 0.1, -0.35: 0.45 apart, no line
    space = world_space(ex.world, ex.types)
    line_of = dict(zip(space.names, space.attributes["line"], strict=True))
    assert line_of["container:row{b1,b2,b3}"] == "line:no,no"
    ex = _fixture_in_a_row(tmp_path)
    space = world_space(ex.world, ex.types)
    line_of = dict(zip(space.names, space.attributes["line"], strict=True))
    assert line_of["container:row{b1,b2,b3}"] == "line:row,yes"
    assert line_of["container:group{b1,b2,b3}"] == line_of["container:column{b1,b2,b3}"] == "line:row,no"
    assert line_of["container:row{b1,b2}"] == "line:run-row,yes"


def test_the_container_convention_switched_off_leaves_the_dcgs_own_root(tmp_path):
    """(Kept by every phrase when on: tests/test_h2sl_conventions.py.)"""
    examples = read_corpus(write_corpus(tmp_path, n_worlds=2, seed=2)[0].parent)
    model = H2slModel(plural_container=False, nonempty_root=False).fit(examples[:6])
    e = next(x for x in examples[6:] if x.instruction == "two blocks on the right")
    assert model.ground(e).root == model.dcg_.infer(e.tree, (e.world, e.types)).root
    assert model.dcg_.domain.constrain_assignments(None, e.tree, [], np.zeros((1, 3)), [[(0.0, (1,))]]) == [
        [(0.0, (1,))]]


def test_context_tokens_say_a_line_of_the_type_and_number_said_and_where_a_childs_object_stands(tmp_path):
    from lpmtool.dcg.hashing import token
    from lpmtool.h2sl.domain import H2slDomain

    ex = _fixture_in_a_row(tmp_path)
    domain = H2slDomain()
    space = domain.space((ex.world, ex.types))

    def tokens(column, *groundings):
        out = domain.context_tokens(space, ex.tree, [(ex.tree.children[i], space.indices(g))
                                                     for i, g in enumerate(groundings)], None)
        return {space.names[i]: int(out[i, column]) for i in np.flatnonzero(out[:, column])}

    fits, misfits = token("ctx:line_fits"), token("ctx:line_misfits")
    member = token("ctx:o_in_fitting_line")
    three = tokens(8, ["container_type:row"], ["number:3"])
    assert three["container:row{b1,b2,b3}"] == fits and three["object:b1"] == member
    assert "container:group{b1,b2,b3}" not in three  # a group is no line, whatever its blocks
    assert tokens(8, ["container_type:row"], ["number:2"])["container:row{b1,b2,b3}"] == misfits
    assert tokens(8, ["container_type:column"], ["number:3"]) == {}  # the blocks stand in no column
    assert tokens(8, ["container_type:group"], ["number:3"])["container:group{b1,b2,b3}"] == fits  # one group
    # the first child says b1 (the world's leftmost), the second a container of b2 and b3
    where = tokens(0, ["object:b1"], ["container:group{b2,b3}", "object:b2", "object:b3"])
    assert where["object:b1"] == token("ctx:o_said_outside")
    assert where["object:b2"] == where["object:b3"] == token("ctx:o_in_child+said")


def test_each_example_has_one_family_and_the_wrong_roots_are_listed(tmp_path):
    from lpmtool.h2sl.evaluate import example_family

    examples = read_corpus(write_corpus(tmp_path, n_worlds=3, seed=1)[0].parent)
    by_text = {e.instruction: example_family(e) for e in examples}
    assert by_text["the second block from the left"] == "index"  # an ordinal above 1
    assert by_text["the first block from the left"] == "spatial relation"  # index 1: the leftmost
    assert by_text["two blocks on the right"] == by_text["the row of blocks"] == "container"
    summary = cross_validate(examples, folds=3).summary()
    assert sum(n for _, n in summary["root_by_family"].values()) == summary["n"] == len(examples)
    right = sum(r for r, _ in summary["root_by_family"].values())
    assert right == round(summary["root_accuracy"] * summary["n"])
    assert len(summary["wrong_roots"]) == summary["n"] - right
    assert all(w["not_generated"] == [] for w in summary["wrong_roots"])  # every gold root is a candidate
