"""Parsing instructions with the appendix grammar.

`parse(text)` tokenizes (see `lpmtool.language.tokenize`), runs NLTK's chart parser and returns one tree.
The grammar is ambiguous for some sentences (PP attachment with ``NP -> NP PP`` next to ``VP -> VB NP PP``,
``NP -> DT NP``, and ``VP -> VP CC VP`` both between commands and inside a relative clause). The choice is
deterministic and follows what a person means, by three rules:

1. **Coordination of commands binds looser than a relative clause.** An ``and`` followed by a command verb
   (a ``VB``: pick, put) joins two commands at the top of the tree; the commands are parsed one by one and
   chained left to right, ``((A and B) and C)``. So in "pick up the gear that is on your left and put the gear
   in the cup" the relative clause ends before ``and``: the fewest-nodes rule alone would put the whole
   second command inside it (``that is on your left and put ...``). An ``and`` followed by anything else (``is``
   in "that is near the ball and is on your left") stays inside its command.
2. Within one command, the parse with the fewest nodes wins; a missing determiner (the ``extended`` grammar's
   ``NP -> NN`` and kin) is read only when the command has no parse with its determiners. Fewest nodes prefers the flat, lexical rules
   (``DT JJ NN``) over nested ones, which is how the corpus was annotated.
3. Among those, a ``put``'s destination is an object, not a region: in "put the white gear in the yellow cup on
   your left" the cup is on your left (``put [the white gear] [in the yellow cup on your left]``), since a
   place constraint needs an object landmark and nothing can be put *in a gear* "on your left". Parses whose
   ``VP -> VB NP PP`` has a region (``the right``, ``your left``, ``the middle``) as its PP's head lose, and
   so do those whose destination is a relational superlative's PP ("closest to the cup" modifies an object).
   Remaining ties are broken by the lexicographically smallest bracketed string (on the corpus this rule
   picks what that order picked: the 21 instructions with two parses keep their trees, tested).

At most `MAX_PARSES` parses of a command are compared (the chart parser's first ones). If the commands do not
parse one by one, the whole sentence is parsed under rules 2 and 3 alone. Length is bounded
(`MAX_WORDS` in all, `MAX_COMMAND_WORDS` per command) so that a pathological input is a one-line `BadInput`
rather than a parser that runs for minutes: the grammar's recursive rules make the number of parses grow
exponentially with the length of one command.
"""

from __future__ import annotations

from functools import lru_cache

import nltk

from lpmtool.errors import BadInput
from lpmtool.language.canonical import Canonical, canonical, rewrites
from lpmtool.language.grammar import Grammar
from lpmtool.language.grammar import grammar as named_grammar
from lpmtool.language.phrase import Phrase
from lpmtool.language.tokenize import tokenize
from lpmtool.language.words import REGIONS

MAX_PARSES = 64
#: the relational superlatives' prepositions ("closest to"): never a put's destination (rule 3)
_RELATIONAL = frozenset(rewrites().relational)
#: Longest instruction (words) and longest single command accepted; the corpus's longest command has 20 words; a
#: 32-word command of nested PPs parses in ~0.05 s, a 40-word one in ~2 s (the parse forest grows exponentially).
MAX_WORDS = 200
MAX_COMMAND_WORDS = 32


def _shown(tokens: list[str], limit: int = 12) -> str:
    """The tokens for a one-line message, elided in the middle when long."""
    if len(tokens) <= limit:
        return " ".join(tokens)
    return " ".join(tokens[: limit // 2]) + " ... " + " ".join(tokens[-limit // 2:])


def _size(t: nltk.Tree) -> int:
    return sum(1 for _ in t.subtrees())


def all_parses(tokens: list[str], grammar: Grammar | str | None = None) -> list[nltk.Tree]:
    g = named_grammar(grammar)
    parser = _parser(g)
    out = []
    for i, t in enumerate(parser.parse(tokens)):
        out.append(t)
        if i + 1 >= MAX_PARSES:
            break
    return out


@lru_cache(maxsize=16)
def _parser(g: Grammar) -> nltk.ChartParser:
    # NLTK's left-corner chart parser: the bottom-up predictions filtered by the grammar's left corners, so
    # the same parses as `nltk.ChartParser`'s default strategy with fewer edges (the grammars have no empty
    # productions, which the filter would need to see through): 0.89 ms per corpus instruction against 1.95
    # (2026-12-25), every tree the same (`tests/test_parse_strategy.py`). No wall-clock limit (NLTK 3.10's
    # default is 5 s): on a loaded machine it made the same sentence parse or fail by the load; the word bounds
    # above keep every parse short instead
    return nltk.parse.chart.LeftCornerChartParser(g.cfg, max_time=None)


def _best(tokens: list[str], grammar: Grammar) -> nltk.Tree | None:
    trees = all_parses(tokens, grammar.with_determiners) or (
        all_parses(tokens, grammar) if grammar.with_determiners is not grammar else [])
    return min(trees, key=lambda t: (_size(t), _region_destinations(t), str(t))) if trees else None


def _region_destinations(t: nltk.Tree) -> int:
    """How many ``VP -> VB NP PP`` in `t` have a region as the head of their PP's NP (rule 3)."""
    def head(np_tree: nltk.Tree) -> nltk.Tree:
        while len(np_tree) and isinstance(np_tree[0], nltk.Tree) and np_tree[0].label() == "NP":
            np_tree = np_tree[0]
        return np_tree

    count = 0
    for vp in t.subtrees(lambda x: x.label() == "VP"):
        labels = [c.label() if isinstance(c, nltk.Tree) else None for c in vp]
        if labels[:1] == ["VB"] and "NP" in labels and labels[-1] == "PP":
            pp = vp[-1]
            inner = next((c for c in pp if isinstance(c, nltk.Tree) and c.label() == "NP"), None)
            count += inner is not None and tuple(head(inner).leaves()) in REGIONS
            # ... or a relational superlative ("put the cube closest to the cup near the ball": the cube is the
            # one closest to the cup, and the put is near the ball)
            count += isinstance(pp[0], nltk.Tree) and pp[0].label() == "IN" and pp[0][0] in _RELATIONAL
    return count


#: The tags of a command's verb (VBT: the extended grammar's grab/take/lift/get).
COMMAND_VERBS = ("VB", "VBT")


def command_spans(tokens: list[str], grammar: Grammar | str | None = None) -> list[list[str]]:
    """The tokens split into commands: at each ``and`` whose next word is a command verb (VB, VBT)."""
    g = named_grammar(grammar)
    out: list[list[str]] = [[]]
    for i, tok in enumerate(tokens):
        nxt = tokens[i + 1] if i + 1 < len(tokens) else None
        if (tok == "and" and i > 0 and nxt is not None and "CC" in g.lexicon.get(tok, ())
                and any(t in COMMAND_VERBS for t in g.lexicon.get(nxt, ()))):
            out.append([])
            continue
        out[-1].append(tok)
    return out


def parse_tokens(tokens: list[str], grammar: Grammar | str | None = None) -> nltk.Tree:
    """The surface parse of `tokens` (for the ``extended`` grammar before `canonical`'s rewriting)."""
    g = named_grammar(grammar)
    if len(tokens) > MAX_WORDS:
        raise BadInput(f"instruction too long: {len(tokens)} words (at most {MAX_WORDS}): {_shown(tokens)!r}")
    spans = command_spans(tokens, g)
    longest = max(spans, key=len)
    if len(longest) > MAX_COMMAND_WORDS:
        raise BadInput(f"one command is too long: {len(longest)} words (at most {MAX_COMMAND_WORDS}): "
                       f"{_shown(longest)!r}; split it into commands joined by 'and'")
    if g.name != "paper":  # (the paper grammar is parsed exactly as it is)
        g = g.for_tags(frozenset(tag for tok in tokens for tag in g.lexicon.get(tok, ())))
    tree = None
    if len(spans) > 1 and all(spans):
        parts = [_best(span, g) for span in spans]
        if all(p is not None for p in parts):
            tree = _chain(parts)  # type: ignore[arg-type]
    if tree is None:
        tree = _best(tokens, g)
    if tree is None:
        raise BadInput(f"ungrammatical instruction: {_shown(tokens)!r} does not parse with the grammar "
                       "(try the form 'pick up the <adjective> <noun>')")
    return tree


def _chain(commands: list[nltk.Tree]) -> nltk.Tree:
    """``S -> VP`` over the commands' VPs joined left to right by ``VP -> VP CC VP``."""
    vps = [c[0] for c in commands]  # each command parses as (S (VP ...))
    vp = vps[0]
    for nxt in vps[1:]:
        vp = nltk.Tree("VP", [vp, nltk.Tree("CC", ["and"]), nxt])
    return nltk.Tree("S", [vp])


def parse_canonical(text: str, grammar: Grammar | str | None = None, *,
                    antecedent: nltk.Tree | None = None) -> Canonical:
    """Parse `text`; with the ``extended`` grammar, rewritten into the paper's words (`canonical`), its
    pronouns replaced by their antecedents (`antecedent`: the NP a pronoun of the first command means)."""
    g = named_grammar(grammar)
    tree = parse_tokens(tokenize(text, g.lexicon, g.multiword), g)
    return canonical(tree, antecedent) if g.name != "paper" else Canonical(tree)


def parse(text: str, grammar: Grammar | str | None = None, *, antecedent: nltk.Tree | None = None) -> nltk.Tree:
    """Parse `text` to an `nltk.Tree` (``paper`` grammar unless told; with ``extended``, its canonical tree);
    `BadInput` for unknown words, empty or ungrammatical text."""
    return parse_canonical(text, grammar, antecedent=antecedent).tree


def parse_phrases(text: str, grammar: Grammar | str | None = None, *, antecedent: nltk.Tree | None = None) -> Phrase:
    """Parse `text` straight to its phrase tree (with its `Selection`s on the root: `Canonical.phrases`)."""
    return parse_canonical(text, grammar, antecedent=antecedent).phrases()


def normalize(text: str, grammar: Grammar | str | None = None) -> str:
    """The canonical form of an instruction: its tokens joined by single spaces."""
    g = named_grammar(grammar)
    return " ".join(tokenize(text, g.lexicon, g.multiword))
