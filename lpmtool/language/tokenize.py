"""Tokenizing without downloaded NLTK data.

Rules (documented in the README): text is lower-cased; leading/trailing whitespace and runs of whitespace are
ignored; sentence punctuation (``. , ! ? ; :``) is dropped; every remaining token must be a lexicon word.
Empty text is a `BadInput`.
"""

from __future__ import annotations

import re

from lpmtool.errors import BadInput, did_you_mean

_PUNCT = re.compile(r"[.,!?;:]+")


def tokenize(text: str, lexicon: dict[str, object] | None = None) -> list[str]:
    """Split `text` into lexicon words; raise `BadInput` naming the first unknown word."""
    tokens = _PUNCT.sub(" ", text.lower()).split()
    if not tokens:
        raise BadInput("empty instruction: say something like 'pick up the ball'")
    if lexicon is not None:
        for tok in tokens:
            if tok not in lexicon:
                raise BadInput(f"unknown word {tok!r}{did_you_mean(tok, lexicon)}")
    return tokens
