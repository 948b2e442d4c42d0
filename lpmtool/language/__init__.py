"""Grammar, tokenizing, parsing and phrase trees."""

# first: the CFG, tree and chart parser without the rest of NLTK (a cold start ~1.4 s CPU faster; see _nltk)
from lpmtool import _nltk  # noqa: F401
from lpmtool.language.grammar import Grammar, default_grammar
from lpmtool.language.parse import normalize, parse, parse_phrases, parse_tokens
from lpmtool.language.phrase import Phrase, address_of, is_relative_wrapper, phrase_tree, position_of
from lpmtool.language.tokenize import tokenize

__all__ = ["Grammar", "Phrase", "address_of", "default_grammar", "is_relative_wrapper", "normalize", "parse", "parse_phrases",
           "parse_tokens", "phrase_tree", "position_of", "tokenize"]
