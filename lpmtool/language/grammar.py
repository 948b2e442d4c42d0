"""The named grammars as NLTK CFGs, loaded from package data.

Two grammars, both data (``lpmtool/data``): ``paper``, the appendix exactly (``grammar.cfg``: 23 rules, 56
words; the paper-protocol experiments, the corpus and its generator use it), and ``extended``
(``grammar_extended.cfg``), a superset with what a person types besides (plurals, synonyms, pronouns, a missing
determiner); the default of everything interactive. A grammar file separates phrase rules (right-hand sides of
nonterminals only) from the lexicon (preterminal rules with one word each; a multi-word entry such as
``'next to'`` is one token). `Grammar` exposes both views and the counts. `grammar(name)` gives a named one.
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path

import nltk

from lpmtool.paths import DATA_DIR

GRAMMAR_PATH = DATA_DIR / "grammar.cfg"
#: The named grammars: name -> CFG file. ``paper`` is the appendix; ``extended`` is the interactive default.
GRAMMAR_FILES = {"paper": GRAMMAR_PATH, "extended": DATA_DIR / "grammar_extended.cfg"}
#: The grammar of everything interactive (shell, ground, execute, parse, the library's Grounder).
INTERACTIVE_GRAMMAR = "extended"


@dataclass(frozen=True)
class Grammar:
    """A CFG split into phrase rules and a lexicon (word -> POS tags)."""

    cfg: nltk.CFG
    name: str = "paper"

    @classmethod
    def from_file(cls, path: Path = GRAMMAR_PATH, name: str = "paper") -> Grammar:
        return cls(nltk.CFG.fromstring(path.read_text(encoding="utf-8")), name)

    @cached_property
    def multiword(self) -> dict[str, tuple[str, ...]]:
        """The lexicon's multi-word entries by their first word ("next" -> ("next to",)), longest first."""
        out: dict[str, list[str]] = {}
        for w in self.lexicon:
            if " " in w:
                out.setdefault(w.split()[0], []).append(w)
        return {k: tuple(sorted(v, key=lambda x: -len(x.split()))) for k, v in out.items()}

    @cached_property
    def phrase_rules(self) -> list[nltk.grammar.Production]:
        return [p for p in self.cfg.productions() if not p.is_lexical()]

    @cached_property
    def lexical_rules(self) -> list[nltk.grammar.Production]:
        return [p for p in self.cfg.productions() if p.is_lexical()]

    @cached_property
    def lexicon(self) -> dict[str, tuple[str, ...]]:
        """Each word with its POS tags, in grammar order."""
        out: dict[str, list[str]] = {}
        for p in self.lexical_rules:
            out.setdefault(p.rhs()[0], []).append(str(p.lhs()))
        return {w: tuple(tags) for w, tags in out.items()}

    @cached_property
    def words(self) -> list[str]:
        return list(self.lexicon)

    @cached_property
    def preterminals(self) -> list[str]:
        return sorted({str(p.lhs()) for p in self.lexical_rules})

    @cached_property
    def nonterminals(self) -> list[str]:
        return sorted({str(p.lhs()) for p in self.phrase_rules})

    @cached_property
    def words_by_tag(self) -> dict[str, list[str]]:
        out: dict[str, list[str]] = {}
        for p in self.lexical_rules:
            out.setdefault(str(p.lhs()), []).append(p.rhs()[0])
        return out

    @cached_property
    def with_determiners(self) -> Grammar:
        """This grammar without its determinerless NP rules (``NP -> NN``, ``NP -> JJ NN``, ...): the parser
        tries it first, so that a missing determiner is read only where the sentence has no other parse
        (``NP -> DT NP`` over a determinerless NP would otherwise double the parses of every NP)."""
        kept = [p for p in self.cfg.productions() if not _determinerless(p)]
        if len(kept) == len(self.cfg.productions()):
            return self
        return Grammar(nltk.CFG(self.cfg.start(), kept), self.name)

    def for_tags(self, tags: frozenset[str]) -> Grammar:
        """This grammar without the phrase rules that need a preterminal outside `tags` (the POS tags a
        sentence's tokens can take): no parse of that sentence can use them, and NLTK's chart parser pays for
        every rule it holds. Only the rules of the `extended` grammar's own preterminals are dropped (ORD, SIDE:
        `_OPTIONAL_TAGS`), so the grammars a sentence is parsed with are few and cached."""
        missing = frozenset(t for t in _OPTIONAL_TAGS if t not in tags and t in self.preterminals)
        return self._without(missing) if missing else self

    @lru_cache(maxsize=8)  # noqa: B019 - a handful of grammars, each alive for the process
    def _without(self, missing: frozenset[str]) -> Grammar:
        kept = [p for p in self.cfg.productions()
                if p.is_lexical() or not any(str(s) in missing for s in p.rhs() if isinstance(s, nltk.Nonterminal))]
        return Grammar(nltk.CFG(self.cfg.start(), kept), self.name)

    def stats(self) -> dict[str, object]:
        return {
            "rules": len(self.phrase_rules),
            "words": len(self.words),
            "nonterminals": len(self.nonterminals),
            "preterminals": len(self.preterminals),
            "start": str(self.cfg.start()),
        }

    def generate(self, n: int, seed: int = 0, max_depth: int = 12) -> list[str]:
        """`n` distinct sentences sampled top-down with a seeded RNG.

        The grammar is recursive (NP -> NP PP, VP -> VP CC VP) and has ~10^8 sentences, so exhaustive generation
        is out; each nonterminal is expanded by a uniformly chosen production, falling back to the shortest
        non-recursive one beyond `max_depth`. Duplicates are dropped; the result is the same for the same seed.
        """
        rng = random.Random(seed)
        by_lhs: dict[nltk.Nonterminal, list[nltk.grammar.Production]] = {}
        for p in self.cfg.productions():
            by_lhs.setdefault(p.lhs(), []).append(p)

        def terminal_only(p: nltk.grammar.Production) -> bool:
            return all(not isinstance(s, nltk.Nonterminal) or s not in {p.lhs()} for s in p.rhs())

        def expand(sym, depth: int) -> list[str]:
            if not isinstance(sym, nltk.Nonterminal):
                return [sym]
            options = by_lhs[sym]
            if depth > max_depth:
                options = [p for p in options if terminal_only(p)] or options
                options = sorted(options, key=lambda p: len(p.rhs()))[:1]
            prod = rng.choice(options)
            out: list[str] = []
            for s in prod.rhs():
                out.extend(expand(s, depth + 1))
            return out

        seen: dict[str, None] = {}
        attempts = 0
        while len(seen) < n and attempts < 50 * n + 1000:
            attempts += 1
            seen.setdefault(" ".join(expand(self.cfg.start(), 0)), None)
        return list(seen)


#: Preterminals whose phrase rules `Grammar.for_tags` leaves out of a sentence that has no such word (the
#: extended grammar's ordinals: "the second cube from the left").
_OPTIONAL_TAGS = ("ORD", "SIDE")


def _determinerless(p: nltk.grammar.Production) -> bool:
    rhs = p.rhs()
    return (str(p.lhs()) == "NP" and not p.is_lexical() and len(rhs) >= 1
            and str(rhs[0]) not in ("DT", "PRP", "NP") and all(str(s) != "NP" for s in rhs))


@lru_cache(maxsize=1)
def default_grammar() -> Grammar:
    """The packaged appendix grammar, ``paper`` (cached)."""
    return Grammar.from_file()


def grammar(name: str | Grammar | None = None) -> Grammar:
    """The named grammar (``paper`` or ``extended``; None: ``paper``); a `Grammar` is returned as it is.
    An unknown name is a `BadInput` naming the choices."""
    if isinstance(name, Grammar):
        return name
    if name is None or name == "paper":
        return default_grammar()
    if name not in GRAMMAR_FILES:
        from lpmtool.errors import BadInput

        raise BadInput(f"unknown grammar {name!r}: choose one of {', '.join(GRAMMAR_FILES)}")
    return _named(name)


@lru_cache(maxsize=4)
def _named(name: str) -> Grammar:
    return Grammar.from_file(GRAMMAR_FILES[name], name)
