"""Phrase-side feature templates, composed from data.

A template is a name in `PHRASE_TEMPLATES`; a model chooses which ones it uses (a tuple of names), so the LPM and
the SG share one implementation. Every phrase token is conjoined with every candidate token (attribute, match,
lexical and model context tokens) by `hashing.conjoin`, so "word=blue × element_value=blue" or
"type=VP × match:name~name" exist without a class per feature. The ``bias`` token makes each candidate token a
feature on its own.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from lpmtool.dcg.hashing import tokens
from lpmtool.language import Phrase

#: (phrase, child expressed groundings as (child type, summary strings)) -> token strings
Template = Callable[[Phrase, Sequence[tuple[str, Sequence[str]]]], list[str]]


def _words(p: Phrase, _c: Sequence) -> list[str]:
    return [f"w={w}" for w, _ in p.words]


def _word_pos(p: Phrase, _c: Sequence) -> list[str]:
    return [f"wp={w}/{t}" for w, t in p.words]


def _pos(p: Phrase, _c: Sequence) -> list[str]:
    return [f"pos={t}" for _, t in p.words] + ["rule=" + p.type + "->" + " ".join(
        [t for _, t in p.words] + [c.type for c in p.children])]


def _type(p: Phrase, _c: Sequence) -> list[str]:
    return [f"type={p.type}"]


def _child_types(p: Phrase, _c: Sequence) -> list[str]:
    return [f"ct={c.type}" for c in p.children] + [f"nch={len(p.children)}"]


def _child_words(p: Phrase, _c: Sequence) -> list[str]:
    return [f"cw={w}" for c in p.children for w, _ in c.words]


def _child_groundings(_p: Phrase, children: Sequence[tuple[str, Sequence[str]]]) -> list[str]:
    out = []
    for ctype, summaries in children:
        if not summaries:
            out.append(f"cg:{ctype}:empty")
        out.extend(f"cg:{s}" for s in summaries)
    return out


PHRASE_TEMPLATES: dict[str, Template] = {
    "type": _type,
    "words": _words,
    "word_pos": _word_pos,
    "pos": _pos,
    "child_types": _child_types,
    "child_words": _child_words,
    "child_groundings": _child_groundings,
}


def phrase_tokens(templates: Sequence[str], phrase: Phrase,
                  children: Sequence[tuple[str, Sequence[str]]]) -> np.ndarray:
    """Unique token hashes of a phrase (with ``bias``), for the chosen templates."""
    strings = {"bias"}
    for name in templates:
        strings.update(PHRASE_TEMPLATES[name](phrase, children))
    return np.unique(tokens(sorted(strings)))
