"""A word a model never learned a meaning for, read as a known word of the same stem ("gears" as "gear").

Both models learn what words mean from their training phrases (the SG's `Semantics`, the LPM's lexicon). A word
of the `extended` grammar they never saw in training ("gears" when only "gear" was trained on) would reach their
factors as an unknown token: the SG grounded "pick up all the gears" to every object, and the LPM perceived no
label for it. `read_as_known` gives such a word the known word it extends, or that extends it, by at most two
letters (`stem_partner`; "gears" -> "gear", "cans" -> "can"), keeping its POS tag ("the gear" + NNS: still a
plural). The paper's words are never rewritten, so the paper-protocol runs read exactly what they read.
"""

from __future__ import annotations

from collections.abc import Collection

from lpmtool.language.grammar import default_grammar
from lpmtool.language.phrase import Phrase, renamed_words


def stem_partner(word: str, known: Collection[str]) -> str | None:
    """The known word sharing `word`'s stem, one extending the other by at most two letters (the closest in
    length, then the first alphabetically); None if none does."""
    stems = [k for k in known if min(len(k), len(word)) >= 3
             and abs(len(word) - len(k)) <= 2 and (word.startswith(k) or k.startswith(word))]
    return min(stems, key=lambda k: (abs(len(k) - len(word)), k)) if stems else None


def read_as_known(phrases: Phrase, known: Collection[str], keep: Collection[str] = ()) -> Phrase:
    """`phrases` with each word outside the paper's lexicon, `known` and `keep`, that has a `stem_partner` in
    `known`, renamed to it (the same tree when nothing is renamed)."""
    paper = default_grammar().lexicon
    swaps: dict[str, str] = {}
    for p in phrases.walk():
        for w, _ in p.words:
            if w in paper or w in known or w in keep or w in swaps:
                continue
            partner = stem_partner(w, known)
            if partner is not None:
                swaps[w] = partner
    return renamed_words(phrases, swaps) if swaps else phrases
