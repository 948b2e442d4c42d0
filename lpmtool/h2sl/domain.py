"""The DCG domain of h2sl's groundings: the world's symbol space and the world-model context tokens.

The engine (`lpmtool.dcg`) supplies the phrase features, the match tokens (a candidate equals, or shares its
object set, type, relation, index or number with, a grounding a child expressed) and the lexical tokens. This
module adds what only the world model can say, computed from the children's groundings and the words' learned
meanings (the engine's `Lexicon`: "third" means ``idx:3``, "five" ``num:5``, "left" ``rel:left``):

- an object is the i-th most <relation> of a reference set ("the third block from the left"): the reference sets
  are the children's containers (their objects), or every block when no child expressed one; i and the
  relation come from the children's index, relation and object-property groundings and from the words (no
  index: the first, a superlative);
- an object is among, or a container is exactly, the N most <relation> blocks of a reference set ("four blocks on
  the right", N from a number or abstract container);
- an object belongs to a container a child expressed, or a child expressed it (inside or outside such a
  container); a container is a strict subset of one;
- an ordinal without a direction (a child's object property with an index and no ordered relation, "the
  second block" beside a region of the robot) counts outward from the robot (the nearest first);
- a container holds as many blocks as the phrase's words say, and the world's blocks are that many in all, or
  not ("three blocks" in a world of six blocks is an abstract container, in a world of three every block).

Every phrase's assignments then keep h2sl's annotation conventions (`constrain_assignments`,
`lpmtool.h2sl.conventions`).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from lpmtool.dcg.hashing import token
from lpmtool.dcg.lexicon import Lexicon
from lpmtool.dcg.space import SymbolSpace
from lpmtool.h2sl.conventions import constrained, head_number, partitive_domain
from lpmtool.h2sl.symbols import (
    CONTAINER_TYPES,
    DIRECTIONS,
    MAX_INDEX,
    MAX_NUMBER,
    RELATIONS,
    WorldGeometry,
    world_space,
)
from lpmtool.h2sl.words import SEED_MEANINGS
from lpmtool.language import Phrase

#: relations with an order over objects (the ones a rank or a top-N can use)
ORDERED = (*DIRECTIONS, "center")
N_CONTEXT = 10
_T = {s: np.uint64(token(s)) for s in (
    "ctx:size_said", "ctx:size_other", "ctx:all_count_said", "ctx:all_count_other",
    "ctx:line", "ctx:line_fits", "ctx:line_misfits", "ctx:o_in_fitting_line",
    "ctx:o_in_child", "ctx:o_in_child+said", "ctx:o_said", "ctx:o_said_outside", "ctx:c_subset_child", "ctx:ref=child", "ctx:ref=all",
    *(f"ctx:said_{a}@{w}" for a in ("all", "some") for w in ("words", "child")),
    *(f"ctx:{t}@{w}" for t in ("rank", "o_topn", "c_topn") for w in ("child", "all")),
    *(f"ctx:rank:{r}" for r in ORDERED), *(f"ctx:topn:{r}" for r in ORDERED))}
#: value hash -> (slot, value) for the slots the context reads
_VALUES = {token(f"rel:{r}"): ("rel", r) for r in RELATIONS}
_VALUES.update({token(f"idx:{k}"): ("idx", k) for k in range(1, MAX_INDEX + 1)})
_VALUES.update({token(f"num:{n}"): ("num", n) for n in range(1, MAX_NUMBER + 1)})
_VALUES.update({token(f"ctype:{t}"): ("ctype", t) for t in CONTAINER_TYPES})


_SERIALS = itertools.count()


class SeededLexicon(Lexicon):
    """The learned lexicon plus the seed's meanings (`lpmtool.h2sl.words`): the engine's lexical match tokens
    then cover a numeral or synonym the training folds never showed."""

    def fit(self, observations, slot_vocabulary: dict[str, set[int]]) -> SeededLexicon:
        super().fit(observations, slot_vocabulary)
        for word, meanings in SEED_MEANINGS.items():
            seeded = {token(f"{slot}:{value}") for slot, value in meanings}
            known = set(self.meanings_.get(word, np.zeros(0, dtype=np.uint64)).tolist())
            self.meanings_[word] = np.array(sorted(known | seeded), dtype=np.uint64)
        return self


class H2slDomain:
    """What the h2sl model tells the engine. `engine` is the DCG that uses it (its lexicon gives the words'
    meanings); a context is ``(world_model, types)``."""

    phrase_templates = ("type", "words", "pos", "rule", "child_types", "child_groundings")
    summary_attributes = ("kind", "rel")

    def __init__(self, *, seed_lexicon: bool = True, positive_weight: float = 1.0,
                 plural_container: bool = True, number_agreement: bool = True, partitive: bool = True) -> None:
        self.engine: Any = None
        self.plural_container = plural_container
        self.number_agreement = number_agreement
        self.partitive = partitive
        self._serial = next(_SERIALS)  # (what the context memo of a space shared by several models keys on)
        self.seed_lexicon = seed_lexicon
        self.positive_weight = positive_weight

    def lexicon_factory(self) -> Lexicon:
        """The engine's lexicon, with the seed meanings merged in (`SeededLexicon`) when asked for."""
        return SeededLexicon() if self.seed_lexicon else Lexicon()

    def training_weights(self, space: SymbolSpace, children: list, targets: np.ndarray,
                         rng: np.random.Generator) -> np.ndarray:
        """Each expressed candidate weighs `positive_weight` negatives: a phrase expresses a handful of the
        world's hundreds of candidates, and unweighted the factor keeps the best of them just below even
        odds where gold never leaves a phrase empty (4 of the corpus's 1,595 sets are)."""
        return np.where(targets, self.positive_weight, 1.0)

    def space(self, context: Any) -> SymbolSpace:
        world, types = context
        key = "_h2sl_space"
        cached = getattr(world, key, None)
        if cached is None:
            cached = world_space(world, types)
            object.__setattr__(world, key, cached)
        return cached

    def constrain_assignments(self, space: SymbolSpace, phrase: Phrase,
                              children: list[list[tuple[Phrase, np.ndarray]]], log_odds: np.ndarray,
                              best: list[list[tuple[float, tuple[int, ...]]]]) -> list[list[tuple[float, tuple[int, ...]]]]:
        """Each phrase's assignments keep h2sl's container convention, the head noun's number and the partitive
        domain (`lpmtool.h2sl.conventions`), each unless switched off (`plural_container` turns off all three)."""
        if not self.plural_container:
            return best
        number = head_number(phrase, self._collective) if self.number_agreement else None
        within = [partitive_domain(space, c) for c in children] if self.partitive else None
        return constrained(space, log_odds, best, number, within)

    def _collective(self, word: str) -> bool:
        """Does the word name a set ("row", "column", "group": a container type in the seed or the learned
        lexicon)?"""
        if self.seed_lexicon and any(slot == "ctype" for slot, _ in SEED_MEANINGS.get(word, ())):
            return True
        lexicon = getattr(self.engine, "lexicon_", None)
        return lexicon is not None and "ctype" in lexicon.expected([word])

    @staticmethod
    def release_space(space: SymbolSpace) -> None:
        space.extra.pop("facts_memo", None)

    # ---- what the children and the words say --------------------------------------------------------------
    def _word_facts(self, phrase: Phrase) -> tuple[set[str], set[int], set[int], set[str]]:
        """The relations, indices, numbers and container types the phrase's own words mean (the seed lexicon's
        and the engine's learned lexicon's meanings)."""
        lexicon = getattr(self.engine, "lexicon_", None)
        rels: set[str] = set()
        idxs: set[int] = set()
        nums: set[int] = set()
        ctypes: set[str] = set()
        buckets: dict[str, set] = {"rel": rels, "idx": idxs, "num": nums, "ctype": ctypes}
        words = [w for w, _ in phrase.words]
        if self.seed_lexicon:
            for w in words:
                for slot, value in SEED_MEANINGS.get(w, ()):
                    buckets[slot].add(value)
        if lexicon is None:
            return rels, idxs, nums, ctypes
        for values in lexicon.expected(words).values():
            for v in values.tolist():
                hit = _VALUES.get(int(v))
                if hit is None:
                    continue
                slot, value = hit
                buckets[slot].add(value)
        return rels, idxs, nums, ctypes

    def _facts(self, space: SymbolSpace, phrase: Phrase, children: list[tuple[Phrase, np.ndarray]]) -> dict:
        ex = space.extra
        rels, idxs, nums, ctypes = self._word_facts(phrase)
        word_nums = set(nums)
        said = ({f"rel:{r}" for r in rels} | {f"idx:{k}" for k in idxs} | {f"num:{n}" for n in nums}
                | {f"ctype:{t}" for t in ctypes})
        child_said: set[str] = set()
        shapes = set(ctypes)  # the container types the words or a child's container type said
        sets: list[np.ndarray] = []
        objects: set[int] = set()
        attrs = space.attributes
        ordinal = False  # a child's object property said an ordinal ("[the second block] [beside the robot]")
        for _, idx in children:
            for i in idx.tolist():
                kind = ex["kinds"][i]
                rel, k, n, t = attrs["rel"][i], attrs["idx"][i], attrs["num"][i], attrs["ctype"][i]
                if t is not None:
                    child_said.add(t)
                    if kind == "container_type":
                        shapes.add(t[6:])
                if rel is not None and kind != "region_container" and kind != "region":
                    rels.add(rel[4:])
                    child_said.add(rel)
                if k is not None:
                    idxs.add(int(k[4:]))
                    child_said.add(k)
                    ordinal |= kind == "object_property"
                if n is not None:
                    nums.add(int(n[4:]))
                    child_said.add(n)
                if kind == "container":
                    sets.append(np.array(ex["members"][i], dtype=np.int64))
                elif kind == "object":
                    objects.add(ex["members"][i][0])
        ordered = [r for r in ORDERED if r in rels]
        if not ordered and ordinal:
            ordered = ["near"]  # an ordinal without a direction counts outward from the robot
        return {"rels": ordered, "idxs": sorted(idxs) or [1], "nums": sorted(nums),
                "sets": sets, "objects": objects, "shapes": shapes,
                "said": said, "child_said": child_said, "word_nums": sorted(word_nums)}

    # ---- context tokens -----------------------------------------------------------------------------------
    def context_tokens(self, space: SymbolSpace, phrase: Phrase, children: list[tuple[Phrase, np.ndarray]],
                       lexical_ok: np.ndarray) -> np.ndarray:
        ex = space.extra
        memo = ex.setdefault("facts_memo", {})
        # (the words' meanings are this domain's engine's lexicon's: a world's space is shared by the models
        # of every fold, so the memo is keyed by the domain and its current lexicon)
        key = (self._serial, id(getattr(self.engine, "lexicon_", None)), tuple(w for w, _ in phrase.words),
               tuple(i.tobytes() for _, i in children))
        hit = memo.get(key)
        if hit is not None:
            return hit
        facts = self._facts(space, phrase, children)
        out = np.zeros((len(space), N_CONTEXT), dtype=np.uint64)
        where = "child" if facts["sets"] else "all"
        out[:, 5] = _T[f"ctx:ref={where}"]
        _membership_tokens(ex, facts, out)
        _order_tokens(ex, facts, where, out)
        _said_tokens(ex, facts, out)
        _line_tokens(ex, facts, out)
        _count_tokens(ex, facts, out)
        if facts["sets"]:
            _subset_tokens(ex, facts["sets"], out)
        out.flags.writeable = False
        if len(memo) > 4096:
            memo.clear()
        memo[key] = out
        return out


# ---- the context token columns (each writes its own columns of `out`, in this order) ------------------------
def _membership_tokens(ex: dict, facts: dict, out: np.ndarray) -> None:
    """Column 0 of the objects: in a child's container, one a child expressed itself, or both ("the farthest
    block of the column" grounds to the column's farthest, not to the world's farthest its first child
    expressed)."""
    in_set: set[int] = set()
    for s in facts["sets"]:
        in_set.update(s.tolist())
    said = facts["objects"]
    for group, name in ((in_set & said, "ctx:o_in_child+said"), (in_set - said, "ctx:o_in_child"),
                        (said - in_set, "ctx:o_said_outside" if in_set else "ctx:o_said")):
        if group:
            out[ex["object_rows"][sorted(group)], 0] = _T[name]


def _order_tokens(ex: dict, facts: dict, where: str, out: np.ndarray) -> None:
    """Columns 1–4: the i-th most <relation> object of each reference set (the children's containers, or every
    block), and the N most <relation> objects and the containers of exactly them."""
    geo: WorldGeometry = ex["geometry"]
    obj_rows = ex["object_rows"]  # object row i is world object i (`world_space` adds them first)
    set_rows = ex["set_rows"]
    for ref in facts["sets"] or [geo.blocks]:
        if ref.size == 0:
            continue
        for rel in facts["rels"]:
            order = geo.order(ref, rel)
            for k in facts["idxs"]:
                if k <= len(order):
                    row = obj_rows[order[k - 1]]
                    out[row, 1] = _T[f"ctx:rank@{where}"]
                    out[row, 2] = _T[f"ctx:rank:{rel}"]
            for n in facts["nums"]:
                if n <= len(order):
                    chosen = order[:n]
                    out[obj_rows[chosen], 3] = _T[f"ctx:o_topn@{where}"]
                    out[obj_rows[chosen], 4] = _T[f"ctx:topn:{rel}"]
                    for row in set_rows.get(tuple(sorted(chosen.tolist())), ()):
                        if out[row, 3] == 0:
                            out[row, 3] = _T[f"ctx:c_topn@{where}"]
                            out[row, 4] = _T[f"ctx:topn:{rel}"]


def _said_tokens(ex: dict, facts: dict, out: np.ndarray) -> None:
    """Columns 6 and 7: a constant (relation, index, number, their compounds) whose values the words (6) or the
    children (7) said, all of them or some."""
    for col, values, label in ((6, facts["said"], "words"), (7, facts["child_said"], "child")):
        if not values:
            continue
        hits = np.zeros(len(out), dtype=np.int64)
        wanted = np.zeros(len(out), dtype=np.int64)
        for slot in ("rel", "idx", "num", "ctype"):
            column = ex["slot_values"][slot]
            has = column != ""
            wanted += has
            hits += has & np.isin(column, list(values))
        out[(wanted > 0) & (hits == wanted), col] = _T[f"ctx:said_all@{label}"]
        out[(hits > 0) & (hits < wanted), col] = _T[f"ctx:said_some@{label}"]


def _line_tokens(ex: dict, facts: dict, out: np.ndarray) -> None:
    """Column 8, h2sl's container shape feature: a container of the type said that is one of the world's lines of
    that type and holds the blocks said, by their number ("the column of four blocks") or as a child's container
    ("the row of [seven blocks]"): `line_fits`; a line of another size: `line_misfits`; and the blocks of a line
    that fits (the DCG decides them apart from their container)."""
    if not facts["shapes"]:
        return
    child_sets = {tuple(sorted(c.tolist())) for c in facts["sets"]}
    for ctype in facts["shapes"]:
        rows = ex["line_rows"].get(ctype)
        if rows is None:
            continue
        if not facts["nums"] and not child_sets:
            out[rows, 8] = _T["ctx:line"]
            continue
        fits = np.isin(ex["sizes"][rows], facts["nums"])
        fits |= np.array([ex["members"][r] in child_sets for r in rows.tolist()])
        out[rows, 8] = np.where(fits, _T["ctx:line_fits"], _T["ctx:line_misfits"])
        for r in rows[fits].tolist():
            out[ex["object_rows"][list(ex["members"][r])], 8] = _T["ctx:o_in_fitting_line"]


def _subset_tokens(ex: dict, sets: list[np.ndarray], out: np.ndarray) -> None:
    """Column 0 of the containers: a strict subset of a container a child expressed."""
    membership = ex["membership"]
    sizes = membership.sum(axis=1)
    subset = np.zeros(len(membership), dtype=bool)
    for s in sets:
        inside = np.zeros(membership.shape[1], dtype=bool)
        inside[s] = True
        subset |= ~(membership & ~inside).any(axis=1) & (sizes < s.size)
    out[ex["container_rows"][subset], 0] = _T["ctx:c_subset_child"]


def _count_tokens(ex: dict, facts: dict, out: np.ndarray) -> None:
    """Column 9, when the phrase's own words say a number ("three blocks"): a container holds that many blocks or
    another number (`size_said` / `size_other`), and the world's blocks are, in all, that many or another
    number (`all_count_said` / `all_count_other`: "three blocks" in a world of three blocks can be all of them,
    in a world of six they are an abstract container)."""
    nums = facts["word_nums"]
    if not nums:
        return
    rows = ex["container_rows"]
    out[rows, 9] = np.where(np.isin(ex["sizes"][rows], nums), _T["ctx:size_said"], _T["ctx:size_other"])
    blocks = ex["geometry"].blocks
    out[ex["object_rows"][blocks], 9] = _T["ctx:all_count_said" if blocks.size in nums else "ctx:all_count_other"]
