"""The parser's chart strategy (`lpmtool.language.parse._parser`: NLTK's left-corner chart parser) finds every
parse NLTK's default chart parser finds, on the corpus and on random sentences of both grammars."""

from __future__ import annotations

import importlib

import nltk
import numpy as np
import pytest

from lpmtool.corpus import load_corpus
from lpmtool.language.grammar import grammar
from lpmtool.language.tokenize import tokenize

parse = importlib.import_module("lpmtool.language.parse")


def _random_sentences(g, n: int, seed: int, depth: int = 12) -> list[list[str]]:
    """`n` sentences drawn from the grammar, each production chosen uniformly, the shortest one past `depth`."""
    rng = np.random.default_rng(seed)
    by_lhs: dict = {}
    for p in g.productions():
        by_lhs.setdefault(p.lhs(), []).append(p)

    def expand(symbol, d: int) -> list[str]:
        if not isinstance(symbol, nltk.Nonterminal):
            return [symbol]
        options = by_lhs[symbol]
        p = options[int(rng.integers(len(options)))] if d < depth else min(options, key=lambda q: len(q.rhs()))
        return [w for s in p.rhs() for w in expand(s, d + 1)]

    out = []
    while len(out) < n:
        words = expand(g.start(), 0)
        if len(words) <= parse.MAX_COMMAND_WORDS:
            out.append(words)
    return out


def _all(parser, tokens: list[str]) -> set[str]:
    return {str(t) for t in parser.parse(tokens)}


@pytest.mark.parametrize("name", ["paper", "extended"])
def test_the_left_corner_parser_finds_every_parse_the_default_one_does(name):
    g = grammar(name)
    sentences = [tokenize(i.text, g.lexicon, g.multiword) for i in load_corpus().instructions[:40]]
    sentences += _random_sentences(g.cfg, 60, seed=7)
    fast, default = parse._parser(g), nltk.ChartParser(g.cfg)
    ambiguous = 0
    for tokens in sentences:
        want = _all(default, tokens)
        assert want, tokens  # (every sentence here is grammatical)
        assert _all(fast, tokens) == want, " ".join(tokens)
        ambiguous += len(want) > 1
    assert ambiguous >= 5  # the comparison covers sentences with several parses
