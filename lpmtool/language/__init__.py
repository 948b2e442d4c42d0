"""Grammar, tokenizing, parsing and phrase trees."""

# first: the CFG, tree and chart parser without the rest of NLTK (a cold start ~1.4 s CPU faster; see _nltk)
from lpmtool import _nltk  # noqa: F401
from lpmtool.language.canonical import Canonical, canonical
from lpmtool.language.grammar import GRAMMAR_FILES, INTERACTIVE_GRAMMAR, Grammar, default_grammar, grammar
from lpmtool.language.parse import normalize, parse, parse_canonical, parse_phrases, parse_tokens
from lpmtool.language.phrase import Phrase, address_of, is_relative_wrapper, phrase_tree, position_of
from lpmtool.language.tokenize import tokenize

__all__ = ["GRAMMAR_FILES", "INTERACTIVE_GRAMMAR", "Canonical", "Grammar", "Phrase", "address_of", "canonical",
           "default_grammar", "grammar", "is_relative_wrapper", "normalize", "parse", "parse_canonical",
           "parse_phrases", "parse_tokens", "phrase_tree", "position_of", "tokenize"]
