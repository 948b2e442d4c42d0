"""Phrase trees: the structure the DCG runs over.

A phrase is a phrase-level constituent of the parse (S, VP, NP, PP, PRT, SBAR, WHNP). Its `words` are the
(word, POS) pairs of its direct preterminal children, in order; its `children` are its phrase-level children.
Each phrase has a stable `address`: its NLTK tree position written as ``/`` + positions joined by ``/``
(root ``/``, the root's first child ``/0``, that child's third child ``/0/2``). Addresses are what annotations
refer to.

The root of an `extended` parse may carry `selections` (`lpmtool.language.canonical`): for an object phrase said
with an ordinal ("the second cube from the left") or a relational superlative ("the cube closest to the cup"),
which of its words' objects it means, decided by the reference semantics (`lpmtool.reference`) after grounding.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import nltk


def address_of(position: tuple[int, ...]) -> str:
    return "/" + "/".join(str(i) for i in position)


def position_of(address: str) -> tuple[int, ...]:
    parts = [p for p in address.split("/") if p != ""]
    return tuple(int(p) for p in parts)


@dataclass(frozen=True)
class Selection:
    """How an object phrase picks one of the objects its (canonical) words ground to.

    ``ordinal``: the `index`-th (1 = first) counted from the `side` (``left``: the leftmost first; robot frame,
    +y); ``closest`` / ``farthest``: the object of the inner NP at `inner` whose centre is closest to (farthest
    from) the landmark NP at `landmark`, on the table plane."""

    kind: str  # ordinal | closest | farthest
    text: str  # the phrase as said ("the second cube from the left")
    index: int = 0
    side: str = "left"
    inner: str = ""
    landmark: str = ""


@dataclass
class Phrase:
    """One phrase node of an instruction."""

    type: str
    address: str
    words: list[tuple[str, str]] = field(default_factory=list)  # (word, POS tag)
    children: list[Phrase] = field(default_factory=list)
    #: (the root only) object phrase address -> its `Selection`
    selections: dict[str, Selection] = field(default_factory=dict)

    @property
    def text(self) -> str:
        """The words this phrase spans, its descendants included, in sentence order."""
        return " ".join(w for w, _ in self.span())

    def span(self) -> list[tuple[str, str]]:
        return self._span

    def walk(self) -> Iterator[Phrase]:
        """Pre-order: this phrase, then each child's subtree."""
        yield self
        for c in self.children:
            yield from c.walk()

    def bottom_up(self) -> list[Phrase]:
        """Children before parents (the DCG's inference order)."""
        out: list[Phrase] = []
        for c in self.children:
            out.extend(c.bottom_up())
        out.append(self)
        return out

    def find(self, address: str) -> Phrase:
        for p in self.walk():
            if p.address == address:
                return p
        raise KeyError(address)

    def addresses(self) -> list[str]:
        return [p.address for p in self.walk()]

    def to_dict(self) -> dict:
        return {
            "type": self.type,
            "address": self.address,
            "words": [list(w) for w in self.words],
            "text": self.text,
            "children": [c.to_dict() for c in self.children],
        }


def phrase_tree(tree: nltk.Tree, selections: dict[str, Selection] | None = None) -> Phrase:
    """Build the phrase tree of a parse tree (preterminals become words of their parent phrase); `selections`
    go on its root."""

    def build(t: nltk.Tree, pos: tuple[int, ...]) -> Phrase:
        ph = Phrase(type=t.label(), address=address_of(pos))
        span: list[tuple[str, str]] = []
        for i, child in enumerate(t):
            if isinstance(child, nltk.Tree) and _is_preterminal(child):
                pair = (child[0], child.label())
                ph.words.append(pair)
                span.append(pair)
            elif isinstance(child, nltk.Tree):
                sub = build(child, pos + (i,))
                ph.children.append(sub)
                span.extend(sub._span)
        ph._span = span  # type: ignore[attr-defined]
        return ph

    root = build(tree, ())
    if selections:
        root.selections = dict(selections)
    return root


def renamed_words(phrases: Phrase, swaps: dict[str, str]) -> Phrase:
    """A copy of the phrase tree with words renamed (`swaps`: word -> word; POS tags, addresses and the root's
    selections kept)."""

    def copy(p: Phrase) -> Phrase:
        out = Phrase(p.type, p.address, [(swaps.get(w, w), t) for w, t in p.words], [copy(c) for c in p.children])
        out._span = [(swaps.get(w, w), t) for w, t in p.span()]  # type: ignore[attr-defined]
        return out

    root = copy(phrases)
    root.selections = dict(phrases.selections)
    return root


def _is_preterminal(t: nltk.Tree) -> bool:
    return len(t) == 1 and not isinstance(t[0], nltk.Tree)


def is_relative_wrapper(p: Phrase) -> bool:
    """A relative clause's own nodes: its SBAR, its S and its ``VP -> VBZ PP`` ("that is on your left").

    The annotation guide defines each as meaning exactly what its children mean ("the cube that is near the
    ball" means "the cube near the ball"), in both spaces, so the models pass their children's groundings
    through them instead of learning the copy from the corpus's few relative clauses."""
    if p.type == "SBAR":
        return True
    if p.type == "S":
        return p.address != "/"
    return p.type == "VP" and [w for w, _ in p.words] == ["is"] and len(p.children) == 1
