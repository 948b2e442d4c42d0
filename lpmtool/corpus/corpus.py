"""Loading and writing a corpus directory: instructions, gold node maps and the annotators' corrections.

Layout (docs/CONTRACTS.md, "corpus")::

    <dir>/instructions.jsonl       {"id", "scene", "text", "tree"}
    <dir>/gold.jsonl               {"instruction", "space", "nodes"}   one per instruction and space
    <dir>/annotators/<name>.jsonl  {"instruction", "space", "nodes", "reviewed", "updated"}   append-only log
    <dir>/schema/*.schema.json     copies of the JSON Schemas (the source is lpmtool/data/schema/)
    <dir>/scenes/<id>.json         only in generated corpora: the specs of their generated scenes

Merge order: gold first; then the annotator files in alphabetical order of name (or the order given in
`annotators`), each (instruction, space) record -- the latest line of that file -- replacing the whole node map.

Everything is validated on load (`lpmtool.corpus.validate`); the first problem is a `BadInput` naming
``file:line``, and nothing is returned. A record's tree is checked structurally (its leaves are the text's tokens
and every production is in the grammar); `load_corpus(..., reparse=True)` (used by ``lpmtool corpus validate``)
also re-parses each distinct text and requires the parser's deterministic choice to be the stored tree.

Speed (a 10,000-instruction corpus is 30,000 lines; the annotation TUI opens it): valid lines take short paths
that accept exactly what the full checks accept, and anything else goes through the full checks, which name the
problem -- tree strings are scanned without building an `nltk.Tree` (`_scan_tree`), the `nltk.Tree` and the
phrase tree being built on first use (`_ParsedOnDemand`) and shared by tree string; gold node maps are accepted
by `FastNodeMapCheck`; the garbage collector is paused while loading.
"""

from __future__ import annotations

import gc
import os
import re
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import nltk

from lpmtool.corpus.records import SPACES, AnnotatorRecord, GoldRecord, InstructionRecord, RootGroundings
from lpmtool.corpus.store import annotator_path, atomic_write_text, jsonl_text, list_annotators, read_log
from lpmtool.corpus.store import log as store_log
from lpmtool.corpus.validate import (
    SCHEMA_DIR,
    SCHEMA_FILES,
    FastNodeMapCheck,
    SceneObjects,
    check_node_map,
    default_scene_objects,
    display_path,
    read_jsonl,
    schema_check,
)
from lpmtool.errors import BadInput
from lpmtool.language import Phrase, default_grammar, parse, phrase_tree
from lpmtool.paths import corpus_dir

INSTRUCTIONS_FILE = "instructions.jsonl"
GOLD_FILE = "gold.jsonl"
_GOLD_KEYS = frozenset(("instruction", "space", "nodes"))


@dataclass
class Instruction(RootGroundings):
    """One instruction with its merged annotations. `tree` and `phrases` are shared between instructions with
    the same text (parse cache): treat them as read-only. (`load_corpus` returns them as `_ParsedOnDemand`,
    which builds both on first use.)"""

    id: str
    scene: str
    text: str
    tree: nltk.Tree
    phrases: Phrase
    perceptual: dict[str, list[str]]
    task: dict[str, list[str]]
    #: per space, the annotators whose (latest) record for it says reviewed, in merge order
    reviewed_by: dict[str, list[str]] = field(default_factory=lambda: {s: [] for s in SPACES})
    #: per space, where the node map in use came from: "gold" or an annotator's name
    source: dict[str, str] = field(default_factory=lambda: {s: "gold" for s in SPACES})
    template: str | None = None

    def nodes(self, space: str) -> dict[str, list[str]]:
        return self.perceptual if space == "perceptual" else self.task

    @property
    def tree_string(self) -> str:
        return flat_tree(self.tree)


_UNPARSED = object()


class _ParsedOnDemand(Instruction):
    """An `Instruction` whose `tree` and `phrases` are built from its stored tree string when first read.

    The loader has already checked the string (`_scan_tree`: bracketed, every production in the grammar, leaves =
    the text's words, the phrase addresses), so building it later cannot fail; it only costs time (~0.35 ms a
    distinct tree: 3.5 s for a 10,000-instruction corpus of distinct texts, of which the annotation TUI shows a
    handful). Built trees are shared by tree string, as for every `Instruction`.
    """

    _tree_str: str = ""
    _tree: nltk.Tree | None = None
    _phrases: Phrase | None = None

    @property
    def tree(self) -> nltk.Tree:  # type: ignore[override]
        if self._tree is None:
            self._build()
        return self._tree

    @tree.setter
    def tree(self, value: nltk.Tree) -> None:
        self._tree = None if value is _UNPARSED else value

    @property
    def phrases(self) -> Phrase:  # type: ignore[override]
        if self._phrases is None:
            self._build()
        return self._phrases

    @phrases.setter
    def phrases(self, value: Phrase) -> None:
        self._phrases = None if value is _UNPARSED else value

    def _build(self) -> None:
        got = _tree_from_string(self._tree_str)
        if isinstance(got, str):  # not after `_scan_tree` accepted the string; kept as a clear error all the same
            raise BadInput(f"instruction {self.id}: {got}")
        self._tree, self._phrases = got[0], got[1]


@dataclass
class Corpus:
    """A loaded corpus: instructions in file order, plus where they came from."""

    path: Path
    instructions: list[Instruction]
    annotators: list[str]

    def __len__(self) -> int:
        return len(self.instructions)

    def __iter__(self):
        return iter(self.instructions)

    def __getitem__(self, instruction_id: str) -> Instruction:
        try:
            return self._by_id[instruction_id]
        except KeyError:
            raise BadInput(f"no instruction {instruction_id!r} in {display_path(self.path)}") from None

    @property
    def _by_id(self) -> dict[str, Instruction]:
        cache = self.__dict__.get("_by_id_cache")
        if cache is None or len(cache) != len(self.instructions):
            cache = {i.id: i for i in self.instructions}
            self.__dict__["_by_id_cache"] = cache
        return cache

    def by_scene(self) -> dict[str, list[Instruction]]:
        out: dict[str, list[Instruction]] = {}
        for ins in self.instructions:
            out.setdefault(ins.scene, []).append(ins)
        return out


def flat_tree(tree: nltk.Tree) -> str:
    """A tree as a one-line bracketed string, as stored in ``instructions.jsonl``."""
    return " ".join(str(tree).split())


@lru_cache(maxsize=1)
def _grammar_productions() -> frozenset[str]:
    return frozenset(str(p) for p in default_grammar().cfg.productions())


@lru_cache(maxsize=65536)
def _tree_from_string(tree_str: str) -> tuple[nltk.Tree, Phrase, list[str]] | str:
    try:
        tree = nltk.Tree.fromstring(tree_str)
    except ValueError as exc:
        return f"tree is not a bracketed tree ({str(exc).splitlines()[0]})"
    known = _grammar_productions()
    for prod in tree.productions():
        if str(prod) not in known:
            return f"tree uses {str(prod)!r}, which is not a rule of the grammar"
    return tree, phrase_tree(tree), tree.leaves()


_TREE_TOKEN = re.compile(r"\(|\)|[^\s()]+")


_PRETERMINAL = re.compile(r"\(([^\s()]+) ([^\s()]+)\)")
_WORD_SLOT = "_"


@lru_cache(maxsize=65536)
def _scan_tree(tree_str: str) -> tuple[tuple[str, ...], list[str], frozenset[str]] | None:
    """(leaves, phrase addresses in pre-order, the same as a set) of a one-line bracketed tree whose every
    production is a rule of the grammar, without building an `nltk.Tree`; None for anything else, and then
    `_tree_from_string` decides and names the problem.

    Trees of different instructions mostly differ in their words only, so a tree is split into its
    preterminals ``(TAG word)``, checked against the grammar's lexical rules in one set operation, and its
    skeleton (each word replaced by a slot), whose phrasal rules and addresses are worked out once per skeleton
    (`_scan_skeleton`). A tenth of the time of `_tree_from_string` on a corpus of distinct texts.
    """
    pairs = _PRETERMINAL.findall(tree_str)
    skeleton = _scan_skeleton(_PRETERMINAL.sub(rf"(\1 {_WORD_SLOT})", tree_str))
    if skeleton is None or not _grammar_rules()[1].issuperset(pairs):
        return None
    return tuple(word for _tag, word in pairs), skeleton[0], skeleton[1]


@lru_cache(maxsize=1)
def _grammar_rules() -> tuple[frozenset[tuple[str, tuple[str, ...]]], frozenset[tuple[str, str]]]:
    """The grammar's phrasal rules as (lhs, rhs labels) and its lexical rules as (tag, word)."""
    phrasal, lexical = set(), set()
    for prod in default_grammar().cfg.productions():
        rhs = prod.rhs()
        if prod.is_lexical() and len(rhs) == 1:
            lexical.add((str(prod.lhs()), rhs[0]))
        elif not prod.is_lexical():
            phrasal.add((str(prod.lhs()), tuple(str(x) for x in rhs)))
    return frozenset(phrasal), frozenset(lexical)


@lru_cache(maxsize=4096)
def _scan_skeleton(skeleton: str) -> tuple[list[str], frozenset[str]] | None:
    """(phrase addresses in pre-order, as a set) of a tree skeleton whose words are all slots and whose phrasal
    productions are all rules of the grammar; None for anything else (malformed, an unknown rule, an unlabelled
    node, a word outside a preterminal). Addresses follow `lpmtool.language.phrase_tree`: the root and every
    subtree that is not a preterminal is a phrase, addressed by its position among all its parent's children."""
    phrasal = _grammar_rules()[0]
    # a stack entry: [label, children's labels (a word: None), address, pre-order slot]
    stack: list[list] = [["", [], "", -1]]
    slots: list[str | None] = []
    expect_label = False
    for tok in _TREE_TOKEN.findall(skeleton):
        if tok == "(":
            parent = stack[-1]
            address = "/" if len(stack) == 1 else f"{parent[2].rstrip('/')}/{len(parent[1])}"
            parent[1].append("")  # the child's label, filled in when it is read
            stack.append(["", [], address, len(slots)])
            slots.append(address)
            expect_label = True
        elif tok == ")":
            if len(stack) == 1 or expect_label:
                return None
            label, kids, _address, slot = stack.pop()
            if kids == [None]:  # a preterminal: a word of its parent's phrase, not a phrase (the root excepted)
                if len(stack) > 1:
                    slots[slot] = None
            elif None in kids or (label, tuple(kids)) not in phrasal:
                return None
            stack[-1][1][-1] = label
        elif expect_label:
            stack[-1][0] = tok
            expect_label = False
        elif tok != _WORD_SLOT or len(stack) == 1:
            return None
        else:
            stack[-1][1].append(None)
    if len(stack) != 1 or len(stack[0][1]) != 1:
        return None
    addresses = [a for a in slots if a is not None]
    return addresses, frozenset(addresses)


@lru_cache(maxsize=65536)
def _reparse(text: str) -> str:
    return flat_tree(parse(text))


def _instruction_tree(rec: InstructionRecord, where: str, reparse: bool) -> tuple[nltk.Tree, Phrase]:
    got = _tree_from_string(rec.tree)
    if isinstance(got, str):
        raise BadInput(f"{where}: {got}")
    tree, phrases, leaves = got
    if leaves != rec.text.split():
        raise BadInput(f"{where}: tree's words {' '.join(leaves)!r} are not the text {rec.text!r}")
    if reparse:
        try:
            now = _reparse(rec.text)
        except BadInput as exc:
            raise BadInput(f"{where}: text no longer parses: {exc}") from None
        if now != rec.tree:
            raise BadInput(f"{where}: tree differs from today's parse of the text {now!r} (grammar or parser "
                           "changed since the corpus was built: rebuild it)")
    return tree, phrases


@contextmanager
def _collector_paused() -> Iterator[None]:
    """Pause the cyclic garbage collector while loading.

    Loading builds about a million small dicts, lists and strings that all stay alive and hold no reference
    cycles; each allocation burst makes the collector traverse every young (and, every so often, every old)
    container again, which was ~40% of the loading time of a 10,000-instruction corpus. Reference counting still
    frees everything that is dropped; the collector's previous state is restored even on an error.
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def load_corpus(path: str | os.PathLike[str] | None = None, annotators: Sequence[str] | None = None, *,
                scene_objects: SceneObjects | None = None, reparse: bool = False,
                schema: bool = False) -> Corpus:
    """Load and validate a corpus directory (default `lpmtool.paths.corpus_dir()`), merging annotators.

    Parameters
    ----------
    path
        The corpus directory.
    annotators
        Annotator names to merge after gold, in this order; None = every ``annotators/*.jsonl`` alphabetically;
        ``[]`` = gold only.
    scene_objects
        Scene id -> its true object ids (default: ``<dir>/scenes/<id>.json``, then `lpmtool.world.load_spec`).
    reparse
        Also require each text's parse today to equal its stored tree (slower; ``corpus validate`` does it).
    schema
        Also validate every line with the JSON Schema itself (slower; ``corpus validate`` does it).
    """
    root = Path(path) if path is not None else corpus_dir()
    if not root.is_dir():
        raise BadInput(f"{display_path(root)}: no such corpus directory (build one with lpmtool corpus build)")
    loader = _Loader(root, scene_objects or default_scene_objects(root), reparse=reparse, schema=schema)
    names = list_annotators(root) if annotators is None else list(annotators)
    with _collector_paused():
        loader.read_instructions()
        loader.merge_gold()
        for name in names:
            loader.merge_annotator(name)
    return Corpus(root, loader.instructions, names)


class _Loader:
    """The state of one `load_corpus` call: the instructions read so far, where each came from, and the scenes'
    object ids. Valid gold lines take `_take_gold_fast`; any other line goes through the full checks, which
    raise the first problem as ``file:line: what is wrong``."""

    def __init__(self, root: Path, resolve: SceneObjects, *, reparse: bool, schema: bool) -> None:
        self.root = root
        self.resolve = resolve
        self.reparse = reparse
        self.schema = schema
        self.instructions: list[Instruction] = []
        self.by_id: dict[str, Instruction] = {}
        self.origin: dict[str, str] = {}
        self.scene_ids: dict[str, frozenset[str]] = {}
        #: instruction id -> its phrase addresses in pre-order, and as a set (shared by tree string)
        self.addresses: dict[str, tuple[list[str], frozenset[str]]] = {}
        self.fast = FastNodeMapCheck()

    def read_instructions(self) -> None:
        for where, obj in read_jsonl(self.root / INSTRUCTIONS_FILE):
            if self.schema:
                schema_check("instructions", obj, where)
            rec = InstructionRecord.from_json(obj, where)
            if rec.id in self.by_id:
                raise BadInput(f"{where}: duplicate instruction id {rec.id!r} (first at {self.origin[rec.id]})")
            ins = None if self.reparse else self._unparsed(rec)
            if ins is None:  # the full checks (and their messages), or `reparse`
                tree, phrases = _instruction_tree(rec, where, self.reparse)
                ins = Instruction(rec.id, rec.scene, rec.text, tree, phrases, {}, {}, template=rec.template)
                self.addresses[rec.id] = (_addresses(phrases), _address_set(phrases))
            self.instructions.append(ins)
            self.by_id[rec.id] = ins
            self.origin[rec.id] = where

    def _unparsed(self, rec: InstructionRecord) -> Instruction | None:
        """The instruction with its tree built on first use, when its tree string passes every check; else None."""
        scanned = _scan_tree(rec.tree)
        if scanned is None or scanned[0] != tuple(rec.text.split()):
            return None
        ins = _ParsedOnDemand(rec.id, rec.scene, rec.text, _UNPARSED, _UNPARSED, {}, {}, template=rec.template)
        ins._tree_str = rec.tree
        self.addresses[rec.id] = (scanned[1], scanned[2])
        return ins

    def objects_of(self, ins: Instruction) -> frozenset[str]:
        if ins.scene not in self.scene_ids:
            try:
                self.scene_ids[ins.scene] = self.resolve(ins.scene)
            except BadInput as exc:
                raise BadInput(f"{self.origin[ins.id]}: {exc}") from None
        return self.scene_ids[ins.scene]

    def check(self, rec: GoldRecord | AnnotatorRecord, where: str) -> Instruction:
        """The full content checks of a shape-checked record (`BadInput` on the first problem)."""
        ins = self.by_id.get(rec.instruction)
        if ins is None:
            raise BadInput(f"{where}: unknown instruction {rec.instruction!r} (not in {INSTRUCTIONS_FILE})")
        check_node_map(rec.nodes, rec.space, self.addresses[ins.id][0], self.objects_of(ins), where)
        return ins

    def passes_fast(self, ins: Instruction | None, space: str, nodes: object) -> bool:
        """True when the node map would pass every check of `check` (the scene's ids already resolved)."""
        if ins is None or ins.scene not in self.scene_ids:
            return False  # (a scene's first record resolves its objects on the full path)
        return self.fast.ok(nodes, space, self.addresses[ins.id][1], self.scene_ids[ins.scene])

    def merge_gold(self) -> None:
        seen: dict[tuple[str, str], str] = {}
        for where, obj in read_jsonl(self.root / GOLD_FILE):
            if not self.schema and self._take_gold_fast(obj, where, seen):
                continue
            if self.schema:
                schema_check("gold", obj, where)
            rec = GoldRecord.from_json(obj, where)
            key = (rec.instruction, rec.space)
            if key in seen:
                raise BadInput(f"{where}: second gold record for {rec.instruction} ({rec.space}); first at "
                               f"{seen[key]}")
            ins = self.check(rec, where)
            seen[key] = where
            ins.nodes(rec.space).update(rec.nodes)
        for ins in self.instructions:
            for space in SPACES:
                if (ins.id, space) not in seen:
                    raise BadInput(f"{display_path(self.root / GOLD_FILE)}: no {space} record for instruction "
                                   f"{ins.id} ({self.origin[ins.id]})")

    def _take_gold_fast(self, obj: object, where: str, seen: dict[tuple[str, str], str]) -> bool:
        """Merge a gold line that passes every check; False (nothing merged): the full checks decide."""
        if type(obj) is not dict or obj.keys() != _GOLD_KEYS:
            return False
        iid, space = obj["instruction"], obj["space"]
        ins = self.by_id.get(iid) if type(iid) is str else None
        if ins is None or space not in SPACES or (iid, space) in seen or not self.passes_fast(ins, space, obj["nodes"]):
            return False
        seen[(iid, space)] = where
        ins.nodes(space).update(obj["nodes"])
        return True

    def merge_annotator(self, name: str) -> None:
        """Replace node maps by the latest record per (instruction, space) of one annotator's file."""
        apath = annotator_path(self.root, name)
        if not apath.exists():
            raise BadInput(f"{display_path(apath)}: no such annotator file (known: "
                           f"{', '.join(list_annotators(self.root)) or 'none'})")
        latest: dict[tuple[str, str], tuple[str, AnnotatorRecord]] = {}
        good, notice = read_log(apath)  # torn or malformed lines moved aside, with a notice, never fatal
        if notice:
            store_log.warning("lpmtool: notice: %s", notice)
        for where, obj in good:
            if self.schema:
                schema_check("annotator", obj, where)
            rec = AnnotatorRecord.from_json(obj, where)
            latest[(rec.instruction, rec.space)] = (where, rec)
        for (iid, space), (where, rec) in latest.items():
            ins = self.by_id.get(iid)
            if not self.passes_fast(ins, space, rec.nodes):
                ins = self.check(rec, where)
            target = ins.nodes(space)
            target.clear()
            target.update(rec.nodes)
            ins.source[space] = name
            if rec.reviewed:
                ins.reviewed_by[space].append(name)


def _addresses(phrases: Phrase) -> list[str]:
    cached = getattr(phrases, "_corpus_addresses", None)
    if cached is None:
        cached = phrases.addresses()
        phrases._corpus_addresses = cached  # type: ignore[attr-defined]
    return cached


def _address_set(phrases: Phrase) -> frozenset[str]:
    cached = getattr(phrases, "_corpus_address_set", None)
    if cached is None:
        cached = frozenset(_addresses(phrases))
        phrases._corpus_address_set = cached  # type: ignore[attr-defined]
    return cached


def write_corpus(path: str | os.PathLike[str], instructions: Iterable[InstructionRecord],
                 gold: Iterable[GoldRecord]) -> None:
    """Write ``instructions.jsonl``, ``gold.jsonl`` and the schema copies atomically (annotators untouched)."""
    root = Path(path)
    root.mkdir(parents=True, exist_ok=True)
    atomic_write_text(root / INSTRUCTIONS_FILE, jsonl_text([r.to_json() for r in instructions]))
    atomic_write_text(root / GOLD_FILE, jsonl_text([r.to_json() for r in gold]))
    for name in SCHEMA_FILES.values():
        atomic_write_text(root / "schema" / name, (SCHEMA_DIR / name).read_text(encoding="utf-8"))
