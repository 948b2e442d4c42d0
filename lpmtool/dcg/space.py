"""A symbol space: the candidate groundings of one phrase, described by categorical attributes.

The DCG knows nothing about perception or scenes. A model describes each candidate by a few named attributes
(strings, or None): e.g. a perceptual symbol ``ld:chips_can|cd:red`` has ``family=ld|cd``, ``element=ld:chips_can``,
``condition=cd:red``, ``element_value=chips_can``...; a task symbol ``constraint:pick(c3)`` has ``kind=constraint``,
``value=pick``. From these the engine derives, vectorised over all candidates:

- attribute tokens (``family=ld|cd``), the candidate side of the phrase × candidate conjunctions;
- match tokens: whether the candidate's attribute `a` equals attribute `b` of some grounding the child phrases
  expressed (``name~name`` = "a child already expressed this very symbol", ``condition~element`` = "my condition is
  an element a child expressed"): this is how groundings flow bottom-up;
- lexical tokens: whether the candidate's value slots agree with what the phrase's words mean (see `Lexicon`).

All attribute values are stored as token hashes (0 = no value), so every comparison is a numpy operation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lpmtool.dcg.hashing import PAD, mix, token, token_array

_ALL_MATCH = np.uint64(token("lex:all_match"))
_SOME_MISMATCH = np.uint64(token("lex:some_mismatch"))
_NO_ROWS = np.zeros(0, dtype=np.int64)
_NO_ROWS.flags.writeable = False
#: at most this many static token matrices are kept per space (`SymbolSpace.static_tokens`)
_STATIC_TABLES_KEPT = 64
#: (match pair, child phrase type) -> match token (see `SymbolSpace._match_token`)
_MATCH_TOKENS: dict[tuple[tuple[str, str], str], np.uint64] = {}


def member(column: np.ndarray, wanted: Sequence[int]) -> np.ndarray:
    """``np.isin(column, wanted)`` for token hashes. Phrases and children want a handful of values, and a few
    equality tests cost less than `np.isin`'s sort and bookkeeping."""
    if len(wanted) > 16:
        return np.isin(column, np.array(wanted, dtype=np.uint64))
    hit = np.zeros(column.shape, dtype=bool)
    for v in wanted:
        hit |= column == np.uint64(v)
    return hit


@dataclass
class SymbolSpace:
    """Candidates of a phrase.

    Parameters
    ----------
    names : the candidate symbol names, in a fixed order.
    attributes : attribute name -> per-candidate value (str or None), one list per attribute.
    token_attributes : attributes emitted as candidate tokens (``attr=value``); identifiers that carry no
        meaning across contexts (object ids) belong in `match_attributes` only.
    match_pairs : (a, b) pairs for match tokens (candidate attribute a ∈ children's attribute b values).
    value_slots : attributes whose values the lexicon speaks about (e.g. colour, geometry).
    extra : model-specific per-candidate arrays (e.g. argument object indices), opaque to the engine.
    """

    names: list[str]
    attributes: Mapping[str, Sequence[str | None]]
    token_attributes: tuple[str, ...]
    match_pairs: tuple[tuple[str, str], ...] = ()
    value_slots: tuple[str, ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)
    #: memos of one inference (`begin_inference` empties them): lexical and spelled tokens by what decides them
    memo: dict[Any, Any] = field(default_factory=dict, repr=False, compare=False)
    #: attribute -> its column's token hashes (`token_array(attributes[attr])`), when the caller has them
    #: already (a model building many spaces of one layout); the others are hashed here
    hashed: Mapping[str, np.ndarray] | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = len(self.names)
        self.values: dict[str, np.ndarray] = {}
        hashed = self.hashed or {}
        for attr, column in self.attributes.items():
            if len(column) != n:
                raise ValueError(f"attribute {attr!r} has {len(column)} values for {n} candidates")
            given = hashed.get(attr)
            self.values[attr] = given if given is not None else token_array(column)
        self.hashed = None  # (not kept: the values are)
        if self.token_attributes:  # one vectorised conjunction of every attribute's name with its values
            v = np.stack([self.values[attr] for attr in self.token_attributes], axis=1)
            names = np.array([token("attr:" + attr) for attr in self.token_attributes], dtype=np.uint64)
            self.attribute_tokens = np.where(v == PAD, PAD, mix(names[None, :], v))
        else:
            self.attribute_tokens = np.zeros((n, 0), dtype=np.uint64)
        #: the distinct values of each value slot in this space (a phrase's expectations are split by them)
        self.slot_values = {s: np.unique(self.values[s][self.values[s] != PAD]) for s in self.value_slots}
        self._value_strings = {s: sorted(set(self.attributes[s]) - {None}) for s in self.value_slots}
        #: per value slot, each value's token and the parts of its name (what `spelled` compares words with)
        self._value_parts = {s: [(token(v), frozenset(v.split("_"))) for v in self._value_strings[s]]
                             for s in self.value_slots}
        #: name part -> (slot position, value position, value token) of the values whose name has that part
        #: (``bleach`` -> bleach_cleanser): `spelled` looks the phrase's words up in it
        self._spelled_index: dict[str, list[tuple[int, int, int]]] = {}
        for j, slot in enumerate(self.value_slots):
            for i, (t, parts) in enumerate(self._value_parts[slot]):
                for part in parts:
                    self._spelled_index.setdefault(part, []).append((j, i, t))
        #: per value slot, the values its candidates hold (PAD included when some hold none)
        self._slot_members = {s: frozenset(self.values[s].tolist()) for s in self.value_slots}
        self._spelled_tokens = {s: np.uint64(token(f"lex:{s}:spelled")) for s in self.value_slots}
        self._match_tokens = [np.uint64(token(f"match:{a}~{b}")) for a, b in self.match_pairs]
        self._slot_tokens = {s: [np.uint64(token(f"lex:{s}:{k}")) for k in ("match", "mismatch", "unknown",
                                                                             "unsupported")]
                             for s in self.value_slots}
        #: lexical tokens that are no evidence for a candidate (mismatch, unsupported, unknown)
        self.no_evidence_tokens = np.array(sorted(int(t) for ts in self._slot_tokens.values() for t in ts[1:])
                                           + [int(_SOME_MISMATCH)], dtype=np.uint64)

    def __len__(self) -> int:
        return len(self.names)

    @property
    def slot_value_sets(self) -> dict[str, frozenset[int]]:
        """`slot_values` as sets (built on first use: what `Lexicon.expected` tests the words' values against)."""
        sets = self.__dict__.get("_slot_value_sets")
        if sets is None:
            sets = self._slot_value_sets = {s: frozenset(v.tolist()) for s, v in self.slot_values.items()}
        return sets

    @property
    def index(self) -> dict[str, int]:
        """Candidate name -> position (built on first use: inference needs no name lookups)."""
        index = self.__dict__.get("_index")
        if index is None:
            index = self._index = {name: i for i, name in enumerate(self.names)}
        return index

    #: the tables a space builds on first use (`release` drops them)
    _LAZY_TABLES = ("_index", "_slot_value_sets", "_static_tables", "_nothing_spelled", "_slot_columns",
                    "_has_value_mask", "_spelled_columns", "_rows_of", "_flat_rows_of", "_value_lists",
                    "_match_positions", "_pairs_by_b")

    def release(self) -> None:
        """Drop the memos and the tables built on first use (they are rebuilt when needed): for a space kept
        alive but done with, such as training's, whose spaces all live until the factor is fitted."""
        self.memo.clear()
        for name in self._LAZY_TABLES:
            self.__dict__.pop(name, None)

    def begin_inference(self) -> None:
        """Forget the previous inference's memos (a space may be kept for several inferences on one context:
        what depends on the words is computed again for each)."""
        self.memo.clear()

    def indices(self, names: Sequence[str]) -> np.ndarray:
        """Positions of `names` in this space (names not in it are skipped)."""
        return np.array([self.index[n] for n in names if n in self.index], dtype=np.int64)

    def match_tokens(self, children: Sequence[tuple[str, np.ndarray]], memo: dict | None = None,
                     out: np.ndarray | tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """(n, len(match_pairs) * len(children)) tokens: candidate attribute a equals attribute b of a grounding
        expressed by that child (the token names the child's phrase type: in "put NP PP" the NP's object is the
        one moved, the PP's the landmark).

        `memo` (a dict the caller keeps for one inference): each child's block depends on its type and expressed
        groundings only, and the beam's combinations share children, so a block is computed once.
        `out`: a zeroed (n, len(match_pairs) * len(children)) view to write into (the caller's wider matrix), or
        two such views of its first rows and of the others (a `SplitRows` head and body: the rows split where the
        first view ends)."""
        k = len(self.match_pairs)
        if out is None:
            out = np.zeros((len(self.names), k * len(children)), dtype=np.uint64)
        split = None
        if isinstance(out, tuple):
            (out, rest), split = out, out[0].shape[0]
        for c, (ctype, child_indices) in enumerate(children):
            if child_indices.size == 0:
                continue
            key = (ctype, tuple(child_indices.tolist()))
            block = memo.get(key) if memo is not None else None
            if block is None:
                block = self._match_block(ctype, child_indices)
                if memo is not None:
                    memo[key] = block
            if split is None:
                out[:, c * k:(c + 1) * k] = block
            else:
                out[:, c * k:(c + 1) * k] = block[:split]
                rest[:, c * k:(c + 1) * k] = block[split:]
        return out

    def _match_block(self, ctype: str, child_indices: np.ndarray) -> np.ndarray:
        """One child's match columns. A child expresses a handful of groundings, so membership in their values
        is a few equality tests (what `np.isin` does for short lists, without its overhead)."""
        k = len(self.match_pairs)
        out = np.zeros(len(self.names) * k, dtype=np.uint64)
        expressed = child_indices.tolist()
        table = self.__dict__.get("_match_positions")
        if table is None:
            table = self._match_positions = {}
        positions, tokens, sizes = [], [], []
        for b, pairs in self._pairs_by_target():
            column = self._value_list(b)
            wanted = sorted({column[i] for i in expressed} - {0})
            if not wanted:
                continue
            # PAD is not among the wanted values, so PAD never matches; the candidates holding each value are
            # a table of the space (`_match_rows`): the rows of `member(self.values[a], wanted)`, here as flat
            # positions of column j, written at once for every pair (distinct values hold distinct rows)
            for j, a in pairs:
                tok = None
                for v in wanted:
                    at = table.get((j, v))
                    if at is None:
                        at = table[(j, v)] = self._match_rows(a, v, j)
                    if at.size:
                        if tok is None:
                            tok = self._match_token(j, ctype)
                        positions.append(at)
                        tokens.append(tok)
                        sizes.append(at.size)
        if positions:
            out[np.concatenate(positions) if len(positions) > 1 else positions[0]] = np.repeat(
                np.array(tokens, dtype=np.uint64), sizes)
        return out.reshape(len(self.names), k)

    def _pairs_by_target(self) -> list[tuple[str, list[tuple[int, str]]]]:
        """The match pairs grouped by the child's attribute b: (b, [(pair index j, candidate attribute a)])."""
        grouped = self.__dict__.get("_pairs_by_b")
        if grouped is None:
            by: dict[str, list[tuple[int, str]]] = {}
            for j, (a, b) in enumerate(self.match_pairs):
                by.setdefault(b, []).append((j, a))
            grouped = self._pairs_by_b = list(by.items())
        return grouped

    def _match_rows(self, attr: str, value: int, j: int) -> np.ndarray:
        """Flat positions of match column j in the candidates holding `value` of `attr` (ascending; empty:
        none), a table of the space built for the values children express."""
        rows = self._rows_holding(attr, value)
        if rows is None:
            return _NO_ROWS
        return self._flat_rows(attr, value, j, rows)

    def _value_list(self, attr: str) -> list[int]:
        """An attribute's value hashes as a Python list (a child's handful of groundings index it)."""
        lists = self.__dict__.setdefault("_value_lists", {})
        hit = lists.get(attr)
        if hit is None:
            hit = lists[attr] = self.values[attr].tolist()
        return hit

    def _flat_rows(self, attr: str, value: int, j: int, rows: np.ndarray) -> np.ndarray:
        """Flat positions of match column j in the rows holding `value` of `attr` (a table of the space)."""
        cache = self.__dict__.setdefault("_flat_rows_of", {})
        hit = cache.get((attr, value, j))
        if hit is None:
            hit = cache[(attr, value, j)] = rows * len(self.match_pairs) + j
        return hit

    def _rows_holding(self, attr: str, value: int) -> np.ndarray | None:
        """The candidates holding `value` of `attr` (ascending; None: none), found on first use and kept with
        the space (a table by value, built only for the values children express)."""
        tables = self.__dict__.setdefault("_rows_of", {})
        key = (attr, value)
        if key in tables:
            return tables[key]
        rows = np.flatnonzero(self.values[attr] == np.uint64(value))
        tables[key] = rows = rows if rows.size else None
        return rows

    def _match_token(self, j: int, ctype: str) -> np.uint64:
        """The token of match pair j with a child of type `ctype`: a function of the pair's and the type's
        names only, so memoised for the process (`_MATCH_TOKENS`; a space lives for one inference, and its
        handful of tokens was recomputed, scalar hashing and all, at every inference)."""
        key = (self.match_pairs[j], ctype)
        t = _MATCH_TOKENS.get(key)
        if t is None:
            t = _MATCH_TOKENS[key] = np.uint64(mix(self._match_tokens[j], token(ctype)))
        return t

    def _spelled_key(self, words: Sequence[str]) -> tuple:
        """Per slot, in value order, the values one of whose name parts is one of the words (what decides the
        spelled tokens)."""
        found = sorted({e for w in set(words) for e in self._spelled_index.get(w, ())})
        if not found:  # (most phrases spell no value)
            return self.__dict__.get("_nothing_spelled") or self.__dict__.setdefault(
                "_nothing_spelled", ((),) * len(self.value_slots))
        per: list[list[int]] = [[] for _ in self.value_slots]
        for j, _, t in found:
            per[j].append(t)
        return tuple(map(tuple, per))

    def spelled(self, words: Sequence[str]) -> np.ndarray:
        """(n, len(value_slots)) tokens: one of the phrase's words spells part of the candidate's value
        (``bleach`` in ``bleach_cleanser``, ``red`` in ``red``): a prior for values never seen in training."""
        return self._spelled(self._spelled_key(words))

    def _spelled(self, hits: tuple) -> np.ndarray:
        """`spelled` from its key (`_spelled_key`)."""
        key = ("spelled", hits)  # the spelled values decide the tokens: memoised for the inference
        out = self.memo.get(key)
        if out is not None:
            return out
        out = np.zeros((len(self.names), len(self.value_slots)), dtype=np.uint64)
        tables = self.__dict__.setdefault("_spelled_columns", {})
        for j, (slot, hit) in enumerate(zip(self.value_slots, hits, strict=True)):
            if hit:
                column = tables.get((slot, hit))
                if column is None:  # a table of the space by spelled values, kept with it
                    column = tables[(slot, hit)] = np.where(member(self.values[slot], hit),
                                                            self._spelled_tokens[slot], PAD)
                out[:, j] = column
        self.memo[key] = out
        return out

    def _lexical_key(self, expected: Mapping[str, np.ndarray]) -> tuple:
        """Per value slot, None (the words expect nothing of it) or the expected values some candidate holds:
        what decides the lexical tokens (`lexical`)."""
        return tuple(None if (exp := expected.get(slot)) is None or exp.size == 0
                     else tuple(sorted(self._slot_members[slot].intersection(exp.tolist())))
                     for slot in self.value_slots)

    def lexical(self, expected: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Lexical tokens (n, len(value_slots)) and a per-candidate "no known mismatch" mask.

        `expected[slot]` holds the value hashes the phrase's words mean for that slot (empty: words say
        nothing about it). A slot with no value (0) while the words expect one is "unknown": an adaptive world
        model did not compute that property, which is different from a mismatch.

        The result depends on the expected values only through those some candidate holds (per slot, and
        whether the words expect any): memoised by them for the inference (the arrays are shared, not copied).
        """
        return self._lexical_memo(self._lexical_key(expected))

    def _lexical_memo(self, held: tuple) -> tuple[np.ndarray, np.ndarray]:
        key = ("lexical", held)
        hit = self.memo.get(key)
        if hit is None:
            hit = self.memo[key] = self._lexical(held)
        return hit

    def static_tokens(self, expected: Mapping[str, np.ndarray], words: Sequence[str]
                      ) -> tuple[np.ndarray, np.ndarray, int]:
        """The attribute, lexical and spelled tokens side by side, the "no known mismatch" mask (`lexical`) and
        the number of attribute columns: the engine's static tokens of a phrase with these expectations and
        words. A table of the space by what decides them (the expected values some candidate holds, the
        spelled values; a world model's candidates hold a handful of values, so a few entries), kept with it
        like the per-slot columns it is made of. Read-only."""
        key = (self._lexical_key(expected), self._spelled_key(words))
        tables = self.__dict__.setdefault("_static_tables", {})
        hit = tables.get(key)
        if hit is None:
            lex, ok = self._lexical_memo(key[0])
            matrix = np.concatenate([self.attribute_tokens, lex, self._spelled(key[1])], axis=1)
            matrix.flags.writeable = False
            ok = ok.view()
            ok.flags.writeable = False
            if len(tables) >= _STATIC_TABLES_KEPT:
                tables.clear()
            hit = tables[key] = (matrix, ok, self.attribute_tokens.shape[1])
        return hit

    def _lexical(self, key: tuple) -> tuple[np.ndarray, np.ndarray]:
        """`lexical` from its memo key: per value slot None (the words expect nothing) or the expected values
        some candidate holds. Each slot's column comes from `_slot_column` (a table of the space)."""
        n = len(self.names)
        out = np.empty((n, len(self.value_slots) + 1), dtype=np.uint64)
        ok = supported = None
        for j, (slot, held) in enumerate(zip(self.value_slots, key, strict=True)):
            column, match, fine = self._slot_column(slot, held)
            out[:, j] = column
            if held is not None:
                ok = fine.copy() if ok is None else np.logical_and(ok, fine, out=ok)
                supported = match.copy() if supported is None else np.logical_or(supported, match, out=supported)
        if ok is None:
            ok = np.ones(n, dtype=bool)
            out[:, -1] = PAD  # nothing expected: nothing supported, no mismatch
        else:
            # every value the candidate has is one the words mean, and it has at least one
            out[:, -1] = np.where(ok & supported & self._has_value(), _ALL_MATCH, np.where(~ok, _SOME_MISMATCH, PAD))
        return out, ok

    def _slot_column(self, slot: str, held: tuple[int, ...] | None
                     ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """One slot's lexical column when the words expect `held` of its values (None: nothing), with the
        candidates holding one of them and those with no known mismatch: a table of the space by value subset
        (a world model's candidates hold a handful of values per slot), kept with it. A candidate without a
        value is "unknown", one holding an expected value a "match", one holding another a "mismatch"."""
        tables = self.__dict__.setdefault("_slot_columns", {})
        hit = tables.get((slot, held))
        if hit is None:
            vals = self.values[slot]
            unknown = vals == PAD
            m, mm, unk, unsupported = self._slot_tokens[slot]
            if held is None:  # a value the words say nothing about (the colour of "the ball")
                hit = (np.where(unknown, PAD, unsupported), None, None)
            else:
                match = member(vals, held)
                hit = (np.where(unknown, unk, np.where(match, m, mm)), match, match | unknown)
            for a in hit:
                if a is not None:
                    a.flags.writeable = False
            tables[(slot, held)] = hit
        return hit

    def _has_value(self) -> np.ndarray:
        """Candidates holding a value in some value slot (a table of the space)."""
        has = self.__dict__.get("_has_value_mask")
        if has is None:
            has = np.zeros(len(self.names), dtype=bool)
            for slot in self.value_slots:
                has |= self.values[slot] != PAD
            self._has_value_mask = has
        return has
