"""The fast loading path the annotation TUI opens big corpora with (`lpmtool.corpus` fast checks, issue 7).

The loader accepts valid lines through `FastNodeMapCheck` and hands every other line to the full checks, so the
fast path must never accept what the full checks refuse (else an invalid corpus would open), and a JSON line must
decode to the same value or the same error as `json.loads`.
"""

from __future__ import annotations

import gc
import json

import pytest

from lpmtool.corpus import load_corpus
from lpmtool.corpus.records import check_nodes
from lpmtool.corpus.validate import FastNodeMapCheck, _decode_line, check_node_map
from lpmtool.errors import BadInput

ADDRS = ["/", "/0", "/0/2"]
IDS = frozenset({"o1", "o2", "o3"})
GOOD = {
    "perceptual": {"/": ["cd:blue", "pd:6dof|gd:sphere"], "/0": ["cd:blue"], "/0/2": []},
    "task": {"/": ["constraint:pick(o1)"], "/0": ["object:o1", "object:o2"], "/0/2": []},
}


def _variants(space: str):
    """Node maps around a valid one: each breaks one rule of `check_nodes` / `check_node_map` (or none)."""
    good = GOOD[space]
    first = "cd:blue" if space == "perceptual" else "object:o1"
    yield good
    yield {**good, "/0/7": []}                              # address not in the tree
    yield {a: v for a, v in good.items() if a != "/0"}      # missing address
    yield {**good, "/0": [first, first]}                    # listed twice
    yield {**good, "/0": first}                             # a string, not a list
    yield {**good, "/0": {first: 1}}                        # a dict whose keys are good names
    yield {**good, "/0": [""]}
    yield {**good, "/0": [3]}
    yield {**good, "/0": [[first]]}                         # unhashable
    yield {**good, "/0": ["cd:purple"]}
    yield {**good, "/0": ["object:o9"]}                     # not in the scene
    yield {**good, "/0": ["constraint:pick(o9)"]}
    yield {**good, "/0": ["gd:sphere|rd:left"]}             # pair outside the five families
    yield {**good, "/0": ["object:o3" if space == "task" else "rd:left"]}  # valid, a name not seen before
    yield ["not", "a", "map"]


def _full_check_passes(nodes, space) -> bool:
    try:
        check_nodes(nodes, "f:1")
        check_node_map(nodes, space, ADDRS, IDS, "f:1")
    except BadInput:
        return False
    return True


@pytest.mark.parametrize("space", ["perceptual", "task"])
def test_fast_node_map_check_agrees_with_the_full_checks(space):
    fast = FastNodeMapCheck()
    verdicts = []
    for nodes in _variants(space):
        full = _full_check_passes(nodes, space)
        assert fast.ok(nodes, space, frozenset(ADDRS), IDS) == full, nodes
        verdicts.append(full)
    assert verdicts.count(True) == 2 and verdicts[0]  # the good map and the extra valid one


def test_fast_task_check_learns_names_per_scene():
    fast = FastNodeMapCheck()
    nodes = {"/": ["object:o3"], "/0": [], "/0/2": []}
    assert fast.ok(nodes, "task", frozenset(ADDRS), IDS)
    assert not fast.ok(nodes, "task", frozenset(ADDRS), frozenset({"o1"}))  # o3 is not in that scene


@pytest.mark.parametrize("line", ['{"a": [1, 2]}', ' {"a": 1}', '{"a": 1} ', '{"a": 1}\r', '{"a": 1} x', '{"a": ',
                                  "[1, 2]", '"s"', "", "nul", "\ufeff{}", '{"a": NaN}'])
def test_decode_line_is_json_loads(line):
    try:
        expected = ("value", json.loads(line))
    except ValueError as exc:
        expected = ("error", str(exc))
    try:
        got = ("value", _decode_line(line))
    except ValueError as exc:
        got = ("error", str(exc))
    assert got == expected or (got[0] == expected[0] == "value" and json.dumps(got[1]) == json.dumps(expected[1]))


def _corpus(tmp_path, gold_tail=""):
    from lpmtool.corpus.corpus import flat_tree
    from lpmtool.language import parse, parse_phrases

    text = "pick up the ball"
    (tmp_path / "instructions.jsonl").write_text(json.dumps(
        {"id": "fx01-0", "scene": "fx01", "text": text, "tree": flat_tree(parse(text))}) + "\n")
    addrs = parse_phrases(text).addresses()
    gold = [{"instruction": "fx01-0", "space": sp, "nodes": {a: [] for a in addrs}} for sp in ("perceptual", "task")]
    (tmp_path / "gold.jsonl").write_text("".join(json.dumps(g) + "\n" for g in gold) + gold_tail)
    return tmp_path


def test_loading_restores_the_garbage_collector_even_on_an_error(tmp_path):
    root = _corpus(tmp_path)
    assert gc.isenabled()
    assert len(load_corpus(root, scene_objects=lambda s: IDS)) == 1
    assert gc.isenabled()
    _corpus(tmp_path, gold_tail='{"instruction": "fx01-0", "space": "task", "nodes": {}}\n')
    with pytest.raises(BadInput, match=r"gold.jsonl:3: second gold record"):
        load_corpus(root, scene_objects=lambda s: IDS)
    assert gc.isenabled()
    gc.disable()
    try:
        load_corpus(_corpus(tmp_path), scene_objects=lambda s: IDS)
        assert not gc.isenabled()  # a caller's choice is kept
    finally:
        gc.enable()


def _stored_trees() -> list[str]:
    from lpmtool.paths import project_root

    out = []
    for root in (project_root() / "corpus", project_root() / "tests" / "fixtures" / "annotate_corpus"):
        path = root / "instructions.jsonl"
        if path.exists():
            out += [json.loads(line)["tree"] for line in path.read_text().splitlines() if line.strip()]
    return out


def test_tree_scan_agrees_with_nltk_on_the_stored_trees():
    import nltk

    from lpmtool.corpus.corpus import _scan_tree
    from lpmtool.language import phrase_tree

    trees = _stored_trees()
    assert trees
    for tree_str in trees:
        tree = nltk.Tree.fromstring(tree_str)
        leaves, addresses, address_set = _scan_tree(tree_str)
        assert list(leaves) == tree.leaves()
        assert addresses == phrase_tree(tree).addresses() and address_set == set(addresses)


@pytest.mark.parametrize("tree_str", [
    "(S (VP (VB pick) (NP (DT the) (NN ball))))",        # VP -> VB NP is not a rule
    "(S (VP (VB pik) (PRT (RP up)) (NP (DT the) (NN ball))))",  # not a word of the lexicon
    "(S (VP (VB pick)", "((S))", "(S x)", "S", "(S (VP (VB pick)) x)", "(S (VP (VB _)))", "(S (VP (VB pick))) (S)",
])
def test_tree_scan_leaves_bad_trees_to_nltk(tree_str):
    from lpmtool.corpus.corpus import _scan_tree, _tree_from_string

    assert _scan_tree(tree_str) is None
    assert isinstance(_tree_from_string(tree_str), str)  # the message the loader reports


def test_instructions_are_parsed_on_first_use_and_pickle(tmp_path):
    import pickle

    import nltk

    from lpmtool.language import phrase_tree

    root = _corpus(tmp_path)
    ins = load_corpus(root, scene_objects=lambda s: IDS).instructions[0]
    stored = json.loads((root / "instructions.jsonl").read_text())["tree"]
    assert ins._tree is None  # not built by loading
    assert ins.phrases.addresses() == phrase_tree(nltk.Tree.fromstring(stored)).addresses()
    assert ins.tree_string == stored
    again = pickle.loads(pickle.dumps(ins))
    assert again.tree == ins.tree and again.phrases.addresses() == ins.phrases.addresses()
    eager = load_corpus(root, scene_objects=lambda s: IDS, reparse=True).instructions[0]
    assert eager.tree == ins.tree and eager.perceptual == ins.perceptual
