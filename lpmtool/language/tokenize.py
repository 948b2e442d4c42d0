"""Tokenizing without downloaded NLTK data.

Rules (documented in the README): text is lower-cased; leading/trailing whitespace and runs of whitespace are
ignored; sentence punctuation (``. , ! ? ; :``) is dropped; a lexicon's multi-word entries (``next to``, ``on top
of``, in the ``extended`` grammar) are joined into one token, the longest that fits first; every remaining token
must be a lexicon word. Empty text is a `BadInput`.
"""

from __future__ import annotations

import re
from collections.abc import Mapping

from lpmtool.errors import BadInput, did_you_mean

_PUNCT = re.compile(r"[.,!?;:]+")


def tokenize(text: str, lexicon: dict[str, object] | None = None,
             multiword: Mapping[str, tuple[str, ...]] | None = None) -> list[str]:
    """Split `text` into lexicon words; raise `BadInput` naming the first unknown word.

    `multiword`: first word -> the multi-word entries it starts, longest first (`Grammar.multiword`)."""
    words = _PUNCT.sub(" ", text.lower()).split()
    if not words:
        raise BadInput("empty instruction: say something like 'pick up the ball'")
    tokens = _join(words, multiword) if multiword else words
    if lexicon is not None:
        for tok in tokens:
            if tok not in lexicon:
                raise BadInput(f"unknown word {tok!r}{did_you_mean(tok, lexicon)}")
    return tokens


def _join(words: list[str], multiword: Mapping[str, tuple[str, ...]]) -> list[str]:
    out: list[str] = []
    i = 0
    while i < len(words):
        for entry in multiword.get(words[i], ()):
            n = entry.count(" ") + 1
            if " ".join(words[i:i + n]) == entry:
                out.append(entry)
                i += n
                break
        else:
            out.append(words[i])
            i += 1
    return out
