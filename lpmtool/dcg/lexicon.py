"""A lexicon learned from the annotations: which slot values a word means.

h2sl hand-writes one feature class per word/grounding relation; here the relation is learned. A word `w`
means value `v` of slot `s` when, over the training phrases whose own words include `w` and that express a
grounding with a value in slot `s`, `v` is among those values in at least `min_fraction` of them (and at least
`min_count` times). "blue" comes to mean colour ``blue``, "cube" geometry ``cuboid``; "the" means nothing.
The DCG turns it into match / mismatch / unknown tokens per candidate, which generalise to combinations of
words and symbols never seen together in training (the LPM's "red chips can").
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable

import numpy as np


class Lexicon:
    def __init__(self, *, min_count: int = 2, min_fraction: float = 0.9) -> None:
        self.min_count = min_count
        self.min_fraction = min_fraction
        self.meanings_: dict[str, dict[str, np.ndarray]] = {}

    def fit(self, observations: Iterable[tuple[Iterable[str], dict[str, set[int]]]]) -> Lexicon:
        """`observations`: (the phrase's own words, slot -> set of value hashes its gold groundings have)."""
        seen: dict[tuple[str, str], int] = defaultdict(int)
        together: dict[tuple[str, str, int], int] = defaultdict(int)
        for words, slot_values in observations:
            for w in set(words):
                for slot, values in slot_values.items():
                    if not values:
                        continue
                    seen[(w, slot)] += 1
                    for v in values:
                        together[(w, slot, v)] += 1
        meanings: dict[str, dict[str, list[int]]] = defaultdict(lambda: defaultdict(list))
        for (w, slot, v), c in sorted(together.items()):
            if c >= self.min_count and c >= self.min_fraction * seen[(w, slot)]:
                meanings[w][slot].append(v)
        self.meanings_ = {w: {s: np.array(sorted(vs), dtype=np.uint64) for s, vs in d.items()}
                          for w, d in meanings.items()}
        return self

    def expected(self, words: Iterable[str]) -> dict[str, np.ndarray]:
        """Slot -> value hashes the words mean (union over the words)."""
        out: dict[str, list[np.ndarray]] = defaultdict(list)
        for w in words:
            for slot, vs in self.meanings_.get(w, {}).items():
                out[slot].append(vs)
        return {s: np.unique(np.concatenate(v)) for s, v in out.items()}
