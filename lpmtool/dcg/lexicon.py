"""A lexicon learned from the annotations: which slot values a word means.

h2sl hand-writes one feature class per word/grounding relation; here the relation is learned. A word `w`
means value `v` of slot `s` when, over the training phrases whose own words include `w` and that express a
grounding with a value in slot `s`, `v` is among those values in at least `min_fraction` of them (and at least
`min_count` times), and `v` is not ubiquitous (a value nearly every grounding has, like the label "other",
means nothing in particular). "blue" comes to mean colour ``blue``, "cube" geometry ``cuboid``; "the" means nothing.
The DCG turns it into match / mismatch / unknown tokens per candidate, which generalise to combinations of
words and symbols never seen together in training (the LPM's "red chips can").
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Mapping, Set

import numpy as np


class Lexicon:
    """Word -> the values it means, pooled over the value slots (a colour word may be an element or a
    condition of a perceptual symbol); `slot_vocabulary_` records which values each slot can take, so that a
    phrase's expectations can be split per slot (`expected`)."""

    def __init__(self, *, min_count: int = 2, min_fraction: float = 0.9) -> None:
        self.min_count = min_count
        self.min_fraction = min_fraction
        self.meanings_: dict[str, np.ndarray] = {}
        self.slot_vocabulary_: dict[str, np.ndarray] = {}

    def fit(self, observations: Iterable[tuple[Iterable[str], set[int]]],
            slot_vocabulary: dict[str, set[int]]) -> Lexicon:
        """`observations`: (the phrase's own words, the value hashes its gold groundings have, any slot)."""
        n_phrases = 0
        base: dict[int, int] = defaultdict(int)
        seen: dict[str, int] = defaultdict(int)
        together: dict[tuple[str, int], int] = defaultdict(int)
        for words, values in observations:
            if not values:
                continue
            n_phrases += 1
            for v in values:
                base[v] += 1
            for w in set(words):
                seen[w] += 1
                for v in values:
                    together[(w, v)] += 1
        meanings: dict[str, list[int]] = defaultdict(list)
        for (w, v), c in sorted(together.items()):
            ubiquitous = base[v] >= self.min_fraction * n_phrases
            if c >= self.min_count and c >= self.min_fraction * seen[w] and not ubiquitous:
                meanings[w].append(v)
        self.meanings_ = {w: np.array(sorted(vs), dtype=np.uint64) for w, vs in meanings.items()}
        self.slot_vocabulary_ = {s: np.array(sorted(v - {0}), dtype=np.uint64) for s, v in slot_vocabulary.items()}
        return self

    def expected(self, words: Iterable[str], space_values: Mapping[str, np.ndarray | Set[int]] | None = None
                 ) -> dict[str, np.ndarray]:
        """Slot -> value hashes the words mean that the slot can take (learned vocabulary ∪ `space_values`:
        per slot an array of value hashes, or a set of them such as `SymbolSpace.slot_value_sets`)."""
        meanings = self.meanings_
        parts = [meanings[w] for w in words if w in meanings]
        if not parts:
            return {}
        # a phrase means a handful of values: set membership in Python beats sorting arrays (union1d, isin)
        pooled = sorted(set().union(*(m.tolist() for m in parts)))
        out = {}
        for slot in self._allowed():
            hit = self.slot_values(slot, pooled, space_values)
            if hit:
                out[slot] = np.array(hit, dtype=np.uint64)
        return out

    def slot_values(self, slot: str, values: Iterable[int],
                    space_values: Mapping[str, np.ndarray | Set[int]] | None = None) -> list[int]:
        """Those of `values` that `slot` can take: its learned vocabulary ∪ the space's values of the slot."""
        allowed = self._allowed().get(slot, frozenset())
        extra = space_values.get(slot) if space_values is not None else None
        if extra is None:
            return [v for v in values if v in allowed]
        if not isinstance(extra, (set, frozenset)):
            extra = set(extra.tolist())
        return [v for v in values if v in allowed or v in extra]

    def _allowed(self) -> dict[str, frozenset[int]]:
        """Per slot, its learned vocabulary as a set (built on first use after `fit`, not pickled: the same for
        every phrase, and rebuilding it per phrase was most of `expected`)."""
        cached = self.__dict__.get("_allowed_sets")
        if cached is None or cached[0] is not self.slot_vocabulary_:
            cached = self._allowed_sets = (self.slot_vocabulary_,
                                           {s: frozenset(v.tolist()) for s, v in self.slot_vocabulary_.items()})
        return cached[1]

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state.pop("_allowed_sets", None)  # a per-process table (`_allowed`)
        return state


class TokenLexicon:
    """Which candidate tokens a word asks for, learned from the gold groundings.

    A word `w` asks for token `t` when the gold groundings of the phrases with `w` all carry `t` in at least
    `min_fraction` of those phrases (and `min_count` times), clearly more often (by `min_lift`) than gold
    groundings in general. "leftmost" comes to ask for "the extreme to the left among the objects the words
    describe", "pick" for "the argument is a child's object". The engine then marks each candidate with
    whether it carries every token its phrase's words ask for: a feature no single word × token conjunction
    expresses as sharply.
    """

    def __init__(self, *, min_count: int = 2, min_fraction: float = 0.9, min_lift: float = 0.3) -> None:
        self.min_count = min_count
        self.min_fraction = min_fraction
        self.min_lift = min_lift
        self.asks_: dict[str, np.ndarray] = {}

    def fit(self, observations: Iterable[tuple[Iterable[str], np.ndarray]]) -> TokenLexicon:
        """`observations`: (the phrase's own words, the tokens every gold grounding of the phrase carries)."""
        n_phrases = 0
        base: dict[int, int] = defaultdict(int)
        seen: dict[str, int] = defaultdict(int)
        together: dict[tuple[str, int], int] = defaultdict(int)
        for words, common in observations:
            n_phrases += 1
            toks = [int(t) for t in np.unique(common) if t != 0]
            for t in toks:
                base[t] += 1
            for w in set(words):
                seen[w] += 1
                for t in toks:
                    together[(w, t)] += 1
        asks: dict[str, list[int]] = defaultdict(list)
        for (w, t), c in sorted(together.items()):
            frac = c / seen[w]
            if c >= self.min_count and frac >= self.min_fraction and frac - base[t] / n_phrases >= self.min_lift:
                asks[w].append(t)
        self.asks_ = {w: np.array(sorted(ts), dtype=np.uint64) for w, ts in asks.items()}
        return self

    def expected(self, words: Iterable[str], memo: dict | None = None) -> np.ndarray:
        """The tokens the words ask for (sorted, distinct; read-only): a function of the fitted lexicon and the
        words, kept in `memo` per distinct words when given (the DCG's `InferenceMemo.expected`: phrases recur
        across instructions)."""
        words = tuple(words)
        hit = memo.get(words) if memo is not None else None
        if hit is None:
            parts = [self.asks_[w] for w in words if w in self.asks_]
            hit = np.unique(np.concatenate(parts)) if parts else np.zeros(0, dtype=np.uint64)
            hit.flags.writeable = False
            if memo is not None:
                if len(memo) > 4096:
                    memo.clear()
                memo[words] = hit
        return hit


class ExplainingLexicon(Lexicon):
    """A `Lexicon` that also learns from a single occurrence by explaining away.

    Starting from the `Lexicon` meanings, each round credits a word `w` with the values of a phrase that the
    phrase's other words do not already mean (its residual). `w` means `v` when `v` is in at least
    `min_fraction` of its non-empty residuals and in at least `min_share` of all its phrases (a word seen
    everywhere, like "the", is explained away and means nothing). "ball" in "the white soccer ball" is explained
    by "soccer", so "ball" means sphere; "farthest" seen once in "the farthest orange block" means what "orange"
    and "block" do not.
    """

    def __init__(self, *, min_count: int = 2, min_fraction: float = 0.9, residual_fraction: float = 0.75,
                 min_share: float = 0.5, rounds: int = 3) -> None:
        super().__init__(min_count=min_count, min_fraction=min_fraction)
        self.residual_fraction = residual_fraction
        self.min_share = min_share
        self.rounds = rounds

    def fit(self, observations: Iterable[tuple[Iterable[str], set[int]]],
            slot_vocabulary: dict[str, set[int]]) -> ExplainingLexicon:
        obs = [(sorted(set(w)), set(v)) for w, v in observations]
        super().fit(obs, slot_vocabulary)
        obs = [(w, v) for w, v in obs if v]
        n = len(obs)
        base: dict[int, int] = defaultdict(int)
        seen: dict[str, int] = defaultdict(int)
        for words, values in obs:
            for v in values:
                base[v] += 1
            for w in words:
                seen[w] += 1
        meanings = {w: {int(v) for v in vs} for w, vs in self.meanings_.items()}
        # words that always occur together ("master chef can") do not explain each other away
        pairs: dict[tuple[str, str], int] = defaultdict(int)
        for words, _ in obs:
            for w in words:
                for o in words:
                    pairs[(w, o)] += 1
        for _ in range(self.rounds):
            count: dict[tuple[str, int], int] = defaultdict(int)
            nonempty: dict[str, int] = defaultdict(int)
            for words, values in obs:
                for w in words:
                    others = set().union(*(meanings.get(o, set()) for o in words
                                           if o != w and not (pairs[(w, o)] == seen[w] == seen[o])))
                    residual = values - others
                    if residual:
                        nonempty[w] += 1
                        for v in residual:
                            count[(w, v)] += 1
            new: dict[str, set[int]] = defaultdict(set)
            for (w, v), c in sorted(count.items()):
                if (c >= self.residual_fraction * nonempty[w] and c >= self.min_share * seen[w]
                        and base[v] < self.min_fraction * n):
                    new[w].add(v)
            if {w: vs for w, vs in new.items() if vs} == meanings:
                break
            meanings = {w: vs for w, vs in new.items() if vs}
        self.meanings_ = {w: np.array(sorted(vs), dtype=np.uint64) for w, vs in sorted(meanings.items()) if vs}
        return self

    def meaning(self, word: str) -> np.ndarray | None:
        """The values `word` means; an unseen plural falls back on its singular ("cubes" -> "cube")."""
        m = self.meanings_.get(word)
        if m is None and len(word) > 3 and word.endswith("s"):
            m = self.meanings_.get(word[:-1])
        return m
