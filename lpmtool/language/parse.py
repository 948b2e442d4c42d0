"""Parsing instructions with the appendix grammar.

`parse(text)` tokenizes (see `lpmtool.language.tokenize`), runs NLTK's chart parser and returns one tree.
The grammar is ambiguous for some sentences (PP attachment with ``NP -> NP PP`` next to ``VP -> VB NP PP``,
and ``NP -> DT NP``). The choice is deterministic: the parse with the fewest nodes wins, ties broken by the
lexicographically smallest bracketed string. Fewest nodes prefers the flat, lexical rules (``DT JJ NN``) over
nested ones, which is how the corpus was annotated.
"""

from __future__ import annotations

from functools import lru_cache

import nltk

from lpmtool.errors import BadInput
from lpmtool.language.grammar import Grammar, default_grammar
from lpmtool.language.phrase import Phrase, phrase_tree
from lpmtool.language.tokenize import tokenize

MAX_PARSES = 64


def _size(t: nltk.Tree) -> int:
    return sum(1 for _ in t.subtrees())


def all_parses(tokens: list[str], grammar: Grammar | None = None) -> list[nltk.Tree]:
    g = grammar or default_grammar()
    parser = _parser(g)
    out = []
    for i, t in enumerate(parser.parse(tokens)):
        out.append(t)
        if i + 1 >= MAX_PARSES:
            break
    return out


@lru_cache(maxsize=4)
def _parser(g: Grammar) -> nltk.ChartParser:
    return nltk.ChartParser(g.cfg)


def parse_tokens(tokens: list[str], grammar: Grammar | None = None) -> nltk.Tree:
    trees = all_parses(tokens, grammar)
    if not trees:
        raise BadInput(f"ungrammatical instruction: {' '.join(tokens)!r} does not parse with the grammar "
                       "(try the form 'pick up the <adjective> <noun>')")
    return min(trees, key=lambda t: (_size(t), str(t)))


def parse(text: str, grammar: Grammar | None = None) -> nltk.Tree:
    """Parse `text` to an `nltk.Tree`; `BadInput` for unknown words, empty or ungrammatical text."""
    g = grammar or default_grammar()
    return parse_tokens(tokenize(text, g.lexicon), g)


def parse_phrases(text: str, grammar: Grammar | None = None) -> Phrase:
    """Parse `text` straight to its phrase tree."""
    return phrase_tree(parse(text, grammar))


def normalize(text: str, grammar: Grammar | None = None) -> str:
    """The canonical form of an instruction: its tokens joined by single spaces."""
    g = grammar or default_grammar()
    return " ".join(tokenize(text, g.lexicon))
