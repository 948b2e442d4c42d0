"""Grammar, tokenizing, parsing and phrase trees."""

from lpmtool.language.grammar import Grammar, default_grammar
from lpmtool.language.parse import normalize, parse, parse_phrases, parse_tokens
from lpmtool.language.phrase import Phrase, address_of, is_relative_wrapper, phrase_tree, position_of
from lpmtool.language.tokenize import tokenize

__all__ = ["Grammar", "Phrase", "address_of", "default_grammar", "is_relative_wrapper", "normalize", "parse", "parse_phrases",
           "parse_tokens", "phrase_tree", "position_of", "tokenize"]
