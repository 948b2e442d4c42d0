from __future__ import annotations

import json

import pytest

from lpmtool.corpus import AnnotatorLog, load_corpus
from lpmtool.corpus.corpus import flat_tree
from lpmtool.corpus.validate import SCHEMA_FILES, load_schema, schema_check
from lpmtool.errors import BadInput
from lpmtool.language import parse
from lpmtool.paths import project_root

SCENE = {"fx01": frozenset({"o1", "o2", "o3"})}


def objects(scene_id):
    if scene_id not in SCENE:
        raise BadInput(f"unknown scene {scene_id!r}")
    return SCENE[scene_id]


def write(path, records):
    path.write_text("".join(json.dumps(r) + "\n" for r in records))


def make_corpus(tmp_path, extra_gold=None):
    texts = ["pick up the ball", "pick up the blue cube and put the blue cube near the crackers box"]
    ins = [{"id": f"fx01-{i}", "scene": "fx01", "text": t, "tree": flat_tree(parse(t))} for i, t in enumerate(texts)]
    gold = []
    for r in ins:
        from lpmtool.language import parse_phrases

        addrs = parse_phrases(r["text"]).addresses()
        gold.append({"instruction": r["id"], "space": "perceptual",
                     "nodes": {a: (["pd:6dof|gd:sphere"] if a == "/" else []) for a in addrs}})
        gold.append({"instruction": r["id"], "space": "task",
                     "nodes": {a: (["constraint:pick(o1)"] if a == "/" else []) for a in addrs}})
    write(tmp_path / "instructions.jsonl", ins)
    write(tmp_path / "gold.jsonl", gold + (extra_gold or []))
    return tmp_path


def test_loads_and_exposes_the_contract(tmp_path):
    c = load_corpus(make_corpus(tmp_path), scene_objects=objects)
    assert [i.id for i in c.instructions] == ["fx01-0", "fx01-1"]
    ins = c["fx01-0"]
    assert ins.scene == "fx01" and ins.text == "pick up the ball"
    assert ins.tree.label() == "S" and ins.phrases.address == "/"
    assert ins.root_perceptual == ["pd:6dof|gd:sphere"]
    assert ins.constraints == ["constraint:pick(o1)"]
    assert set(ins.perceptual) == set(ins.phrases.addresses())
    assert ins.reviewed_by == {"perceptual": [], "task": []}


def test_annotators_merge_after_gold_in_alphabetical_order(tmp_path):
    root = make_corpus(tmp_path)
    nodes = {a: [] for a in load_corpus(root, scene_objects=objects)["fx01-0"].phrases.addresses()}
    with AnnotatorLog(root, "bob") as log:
        log.record("fx01-0", "perceptual", {**nodes, "/": ["gd:sphere"]}, reviewed=True)
    with AnnotatorLog(root, "alice") as log:
        log.record("fx01-0", "perceptual", {**nodes, "/": ["cd:red"]}, reviewed=False)
    c = load_corpus(root, scene_objects=objects)
    assert c["fx01-0"].perceptual["/"] == ["gd:sphere"]   # bob comes after alice
    assert c["fx01-0"].source["perceptual"] == "bob"
    assert c["fx01-0"].reviewed_by["perceptual"] == ["bob"]
    c2 = load_corpus(root, annotators=["bob", "alice"], scene_objects=objects)
    assert c2["fx01-0"].perceptual["/"] == ["cd:red"]
    assert load_corpus(root, annotators=[], scene_objects=objects)["fx01-0"].perceptual["/"] == ["pd:6dof|gd:sphere"]


def _break(tmp_path, fname, lineno, mutate):
    p = tmp_path / fname
    lines = p.read_text().splitlines(keepends=True)
    lines[lineno - 1] = mutate(lines[lineno - 1])
    p.write_text("".join(lines))


def _json_edit(fn):
    def mutate(line):
        obj = json.loads(line)
        fn(obj)
        return json.dumps(obj) + "\n"
    return mutate


@pytest.mark.parametrize("fname,lineno,mutate,message", [
    ("gold.jsonl", 3, _json_edit(lambda o: o["nodes"].__setitem__("/0/2", ["cd:purple"])),
     r"gold.jsonl:3: nodes\['/0/2'\]: unknown perceptual symbol 'cd:purple'"),
    ("gold.jsonl", 4, _json_edit(lambda o: o["nodes"].__setitem__("/", ["constraint:pick(o9)"])),
     r"gold.jsonl:4: nodes\['/'\]: task symbol 'constraint:pick\(o9\)' refers to object 'o9', which is not in the scene"),
    ("gold.jsonl", 1, _json_edit(lambda o: o["nodes"].__setitem__("/0/7", [])),
     r"gold.jsonl:1: nodes\['/0/7'\]: node address not in the parse tree"),
    ("gold.jsonl", 1, _json_edit(lambda o: o["nodes"].pop("/0")), r"gold.jsonl:1: nodes: missing node '/0'"),
    ("gold.jsonl", 2, lambda line: line[:25] + "\n", r"gold.jsonl:2: bad JSON"),
    ("gold.jsonl", 4, lambda line: line[:25], r"gold.jsonl:4: truncated line"),
    ("gold.jsonl", 2, _json_edit(lambda o: o.__setitem__("space", "visual")), r"gold.jsonl:2: space must be"),
    ("gold.jsonl", 2, _json_edit(lambda o: o.__setitem__("instruction", "nope")),
     r"gold.jsonl:2: unknown instruction 'nope'"),
    ("gold.jsonl", 2, _json_edit(lambda o: o.__setitem__("space", "perceptual")),
     r"gold.jsonl:2: second gold record"),
    ("instructions.jsonl", 1, _json_edit(lambda o: o.__setitem__("text", "pick up the bal")),
     r"instructions.jsonl:1: tree's words"),
    ("instructions.jsonl", 2, _json_edit(lambda o: o.__setitem__("scene", "fx99")),
     r"instructions.jsonl:2: unknown scene 'fx99'"),
    ("instructions.jsonl", 1, _json_edit(lambda o: o.__setitem__("tree", "(S (VP (VB pick) (NP (DT the) (NN ball))))")),
     r"instructions.jsonl:1: tree uses 'VP -> VB NP', which is not a rule"),
    ("instructions.jsonl", 1, _json_edit(lambda o: o.pop("tree")), r"instructions.jsonl:1: missing field 'tree'"),
    ("instructions.jsonl", 2, _json_edit(lambda o: o.__setitem__("id", "fx01-0")),
     r"instructions.jsonl:2: duplicate instruction id"),
])
def test_bad_records_name_file_and_line(tmp_path, fname, lineno, mutate, message):
    root = make_corpus(tmp_path)
    _break(root, fname, lineno, mutate)
    with pytest.raises(BadInput, match=message):
        load_corpus(root, scene_objects=objects)


def test_missing_gold_record_is_an_error(tmp_path):
    root = make_corpus(tmp_path)
    lines = (root / "gold.jsonl").read_text().splitlines(keepends=True)
    (root / "gold.jsonl").write_text("".join(lines[:3]))
    with pytest.raises(BadInput, match=r"gold.jsonl: no task record for instruction fx01-1"):
        load_corpus(root, scene_objects=objects)


def test_reparse_catches_a_tree_that_is_not_todays_parse(tmp_path):
    from lpmtool.language.parse import all_parses

    root = make_corpus(tmp_path)
    # an ambiguous text (PP attachment): store a grammatical tree that is not the parser's deterministic choice
    text = "put the cube near the ball near the cup"
    chosen = flat_tree(parse(text))
    other = next(flat_tree(t) for t in all_parses(text.split()) if flat_tree(t) != chosen)
    _break(root, "instructions.jsonl", 1, _json_edit(lambda o: o.update(text=text, tree=other)))
    with pytest.raises(BadInput, match="instructions.jsonl:1: tree differs from today's parse"):
        load_corpus(root, scene_objects=objects, reparse=True)


def test_annotator_record_for_unknown_node_is_reported(tmp_path):
    root = make_corpus(tmp_path)
    with AnnotatorLog(root, "eve") as log:
        log.record("fx01-0", "perceptual", {"/": [], "/9": []}, reviewed=True)
    with pytest.raises(BadInput, match=r"annotators/eve.jsonl:1: nodes\['/9'\]: node address not in the parse tree"):
        load_corpus(root, scene_objects=objects)


def test_schemas_are_valid_and_agree_with_the_fast_checks(tmp_path):
    for kind in SCHEMA_FILES:
        assert load_schema(kind)["type"] == "object"
    good = {"instruction": "a-1", "space": "task", "nodes": {"/": ["object:o1"]}}
    schema_check("gold", good, "g:1")
    with pytest.raises(BadInput, match="g:1: schema"):
        schema_check("gold", {**good, "space": "visual"}, "g:1")
    with pytest.raises(BadInput, match="g:1: schema"):
        schema_check("gold", {**good, "nodes": {"0": []}}, "g:1")
    with pytest.raises(BadInput, match="g:1: schema"):
        schema_check("annotator", good, "g:1")


def test_committed_schema_copies_match_the_source():
    root = project_root()
    for name in SCHEMA_FILES.values():
        committed = root / "corpus" / "schema" / name
        if committed.exists():
            assert committed.read_text() == (root / "lpmtool" / "data" / "schema" / name).read_text()


def test_loading_many_instructions_keeps_every_record(tmp_path):
    """A large corpus loads whole and in order (its speed is benchmarked by benchmarks/tui.py, not timed here)."""
    texts = ["pick up the ball", "pick up the leftmost blue gear", "pick up the cube that is near the ball",
             "pick up the blue cube and put the blue cube near the crackers box"]
    trees = {t: flat_tree(parse(t)) for t in texts}
    from lpmtool.language import parse_phrases

    addrs = {t: parse_phrases(t).addresses() for t in texts}
    n = 3000
    ins, gold = [], []
    for i in range(n):
        t = texts[i % 4]
        ins.append({"id": f"fx01-{i}", "scene": "fx01", "text": t, "tree": trees[t]})
        gold.append({"instruction": f"fx01-{i}", "space": "perceptual", "nodes": {a: ["cd:blue"] for a in addrs[t]}})
        gold.append({"instruction": f"fx01-{i}", "space": "task", "nodes": {a: ["object:o1"] for a in addrs[t]}})
    write(tmp_path / "instructions.jsonl", ins)
    write(tmp_path / "gold.jsonl", gold)
    c = load_corpus(tmp_path, scene_objects=objects)
    assert len(c) == n
    assert [i.id for i in c.instructions] == [f"fx01-{i}" for i in range(n)]
    last = c.instructions[-1]
    assert last.text == texts[(n - 1) % 4]
    assert last.perceptual == {a: ["cd:blue"] for a in addrs[last.text]}
    assert last.task == {a: ["object:o1"] for a in addrs[last.text]}


def test_default_scene_resolver_reads_the_corpus_own_scene_specs(tmp_path, monkeypatch):
    root = make_corpus(tmp_path)
    monkeypatch.setenv("LPMTOOL_SCENES", str(tmp_path / "no-scenes-here"))
    (root / "scenes").mkdir()
    (root / "scenes" / "fx01.json").write_text(json.dumps({"id": "fx01", "objects": [
        {"id": "o1"}, {"id": "o2"}, {"id": "o3"}]}))
    assert len(load_corpus(root)) == 2
    (root / "scenes" / "fx01.json").unlink()
    with pytest.raises(BadInput, match=r"instructions.jsonl:1: unknown scene 'fx01'"):
        load_corpus(root)
