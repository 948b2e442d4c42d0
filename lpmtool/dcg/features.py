"""Phrase-side feature templates, composed from data.

A template is a name in `PHRASE_TEMPLATES`; a model chooses which ones it uses (a tuple of names), so the LPM and
the SG share one implementation. Templates come in two groups, and each group is conjoined with one group of
candidate tokens (`hashing.conjoin`): the *lexical* phrase tokens (words, POS) with the candidate's attribute and
lexical tokens ("word=blue × element_value=blue"), the *structural* ones (rule, child types, the children's
groundings) with the candidate's match and context tokens ("rule=VP->VB PRT NP × match:condition~element").
Conjoining everything with everything would cost three times the features for little gain. The ``bias`` and
``type`` tokens belong to both groups, so each candidate token is also a feature on its own and per phrase type.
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
    return [f"pos={t}" for _, t in p.words]


def _rule(p: Phrase, _c: Sequence) -> list[str]:
    return ["rule=" + p.type + "->" + " ".join([t for _, t in p.words] + [c.type for c in p.children])]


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


def _rule_lex(p: Phrase, c: Sequence) -> list[str]:
    return ["lrule=" + _rule(p, c)[0][5:]]


def _child_function_words(p: Phrase, _c: Sequence) -> list[str]:
    """Words of one-word children (the preposition of a PP, the particle of a PRT)."""
    return [f"cfw={c.words[0][0]}" for c in p.children if len(c.words) == 1]


PHRASE_TEMPLATES: dict[str, Template] = {
    "type": _type,
    "words": _words,
    "word_pos": _word_pos,
    "pos": _pos,
    "rule": _rule,
    "child_types": _child_types,
    "child_words": _child_words,
    "child_groundings": _child_groundings,
    "rule_lex": _rule_lex,
    "child_function_words": _child_function_words,
    "child_function_words_s": _child_function_words,  # the same tokens in the structural group
}


LEXICAL_TEMPLATES = frozenset({"words", "word_pos", "pos", "rule_lex", "child_function_words"})


def phrase_tokens(templates: Sequence[str], phrase: Phrase,
                  children: Sequence[tuple[str, Sequence[str]]]) -> tuple[np.ndarray, np.ndarray]:
    """Unique token hashes of a phrase for the chosen templates: (lexical group, structural group)."""
    shared = {"bias", *_type(phrase, children)}
    lexical, structural = set(shared), set(shared)
    for name in templates:
        (lexical if name in LEXICAL_TEMPLATES else structural).update(PHRASE_TEMPLATES[name](phrase, children))
    # np.unique sorts the hashes, so the strings' order does not matter (no sorting them first)
    return np.unique(tokens(lexical)), np.unique(tokens(structural))
