"""What each phrase of an instruction means under the annotation guide (``corpus/GUIDE.md``).

`interpret(phrases)` walks the phrase tree of a parse and gives every node a meaning:

- an object-denoting NP -> `Description` (determiner, plural, colour, class, superlative, relations);
- a region NP (``your left``, ``the middle``) -> `Region`;
- a PP, a relative clause's ``is`` VP, its S and its SBAR -> `Relation` (preposition + landmark);
- a command VP or the root S -> a tuple of `Pick` / `Place` actions (``VP CC VP`` concatenates);
- PRT (``up``) and WHNP (``that``) -> None.

The meaning depends on the words and the tree only, never on a scene: resolving it in a scene is
`lpmtool.corpus.resolve`. Phrases the guide gives no meaning to (``put up the ball``, ``the box``, ``all the
cube``) raise `BadInput` naming the phrase.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from lpmtool.corpus.guide import REGIONS, RELATIONS, SUPERLATIVES, nouns
from lpmtool.errors import BadInput
from lpmtool.language import Phrase
from lpmtool.symbols.vocabulary import COLORS


@dataclass(frozen=True)
class Region:
    """A third of the table: ``left`` (+y), ``center``, ``right`` (-y)."""

    value: str
    text: str = field(default="", compare=False)


@dataclass(frozen=True)
class Relation:
    """``near|in|on`` + a landmark (objects described by an NP, or a region); in a relational superlative's
    description ("the cube closest to the cup"), ``closest|farthest`` + its landmark."""

    relation: str
    landmark: Description | Region
    text: str = field(default="", compare=False)


@dataclass(frozen=True)
class Description:
    """An NP that denotes objects: ``the leftmost blue gear``, ``all the cubes``, ``the cube near the ball``.

    `cls` is (kind, value): ("geometry", "cuboid"), ("label", "crackers_box"), ("labels", ("crackers_box",
    "pudding_box")) or ("any", None), from the noun table of the perceptual space (`guide.nouns`).
    """

    det: str  # "the" | "all"
    plural: bool
    color: str | None
    cls: tuple[str, str | tuple[str, ...] | None]
    superlative: str | None = None
    relations: tuple[Relation, ...] = ()
    text: str = field(default="", compare=False)
    noun: tuple[str, ...] = field(default=(), compare=False)  # the noun words said (cube vs block)
    ordinal: tuple[int, str] | None = None  # "the second cube from the right": (2, "right")

    @property
    def head(self) -> Description:
        """The description without its relations (what the inner NP of ``NP -> NP PP`` says)."""
        return replace(self, relations=())


@dataclass(frozen=True)
class Pick:
    target: Description


@dataclass(frozen=True)
class Place:
    target: Description
    relation: str
    landmark: Description


Action = Pick | Place
Meaning = Description | Region | Relation | tuple | None


def _bad(phrase: Phrase, why: str) -> BadInput:
    return BadInput(f"the annotation guide gives no meaning to {phrase.type} {phrase.text!r}: {why}")


def interpret(phrases: Phrase, space: str = "full") -> dict[str, Meaning]:
    """Meaning of every phrase node, by address (root ``/`` holds the tuple of actions), with the nouns of the
    perceptual `space` (``full`` or ``paper``)."""
    out: dict[str, Meaning] = {}
    root = _meaning(phrases, out, top=True, table=nouns(space), selections=phrases.selections)
    if not isinstance(root, tuple):
        raise _bad(phrases, "an instruction is a command (pick up ... / put ... near ...)")
    return out


def _meaning(p: Phrase, out: dict[str, Meaning], top: bool = False, table: dict | None = None,
             selections: dict | None = None) -> Meaning:
    table = table if table is not None else nouns()
    selections = selections or {}
    kids = [_meaning(c, out, table=table, selections=selections) for c in p.children]
    words = [w for w, _ in p.words]
    tags = [t for _, t in p.words]
    m: Meaning
    if p.type in ("PRT", "WHNP"):
        m = None
    elif p.type == "S":
        m = kids[0]
        if top and not isinstance(m, tuple):
            raise _bad(p, "an instruction is a command")
    elif p.type == "SBAR":
        m = kids[1]
    elif p.type == "PP":
        rel, landmark = words[0], kids[0]
        if rel not in RELATIONS or not isinstance(landmark, Description | Region):
            raise _bad(p, "a PP is a preposition (near, in, on) and a noun phrase")
        if isinstance(landmark, Region) and rel == "near":
            raise _bad(p, "regions are said with 'on' or 'in' ('on your left', 'in the middle')")
        m = Relation(rel, landmark, p.text)
    elif p.type == "VP":
        m = _vp(p, words, kids)
    elif p.type == "NP":
        m = _np(p, words, tags, kids, table)
        sel = selections.get(p.address)
        if sel is not None and isinstance(m, Description):
            # (the canonical words: "the cube" for "the second cube ...", "the cube near the cup" for "... closest
            # to the cup"; `lpmtool.language.canonical`)
            if sel.kind == "ordinal":
                m = replace(m, ordinal=(sel.index, sel.side), text=sel.text)
            elif m.relations:
                m = replace(m, relations=m.relations[:-1] + (replace(m.relations[-1], relation=sel.kind),),
                            text=sel.text)
    else:
        raise _bad(p, f"unknown phrase type {p.type}")
    out[p.address] = m
    return m


def _vp(p: Phrase, words: list[str], kids: list[Meaning]) -> Meaning:
    if words == ["pick"] and len(kids) == 2 and kids[0] is None and p.children[0].text == "up":
        target = kids[1]
        if not isinstance(target, Description):
            raise _bad(p, "pick up an object, not a region")
        return (Pick(target),)
    if words == ["put"] and len(kids) == 2 and isinstance(kids[0], Description) and isinstance(kids[1], Relation):
        rel = kids[1]
        if not isinstance(rel.landmark, Description):
            raise _bad(p, "a place constraint needs a landmark object (Γ^S has no place-in-region)")
        return (Place(kids[0], rel.relation, rel.landmark),)
    if words == ["and"] and len(kids) == 2 and all(isinstance(k, tuple) for k in kids):
        return kids[0] + kids[1]  # type: ignore[operator]
    if words == ["is"] and len(kids) == 1 and isinstance(kids[0], Relation):
        return kids[0]
    raise _bad(p, "commands are 'pick up NP', 'put NP near|in|on NP', 'VP and VP'")


def _np(p: Phrase, words: list[str], tags: list[str], kids: list[Meaning], table: dict) -> Meaning:
    if not kids:
        if len(words) == 2 and (words[0], words[1]) in REGIONS:
            return Region(REGIONS[(words[0], words[1])], p.text)
        if tags[0] != "DT":
            raise _bad(p, "'your' goes with 'left' or 'right'")
        det, rest, rest_tags = words[0], words[1:], tags[1:]
        superlative = color = None
        if rest_tags and rest_tags[0] == "JJS":
            superlative, rest, rest_tags = rest[0], rest[1:], rest_tags[1:]
        if rest_tags and rest_tags[0] == "JJ":
            color, rest, rest_tags = rest[0], rest[1:], rest_tags[1:]
        noun = tuple(rest)
        if noun not in table:
            raise _bad(p, f"{' '.join(noun)!r} is not an object noun of the guide")
        kind, value, plural = table[noun]
        if det == "all" and not plural:
            raise _bad(p, "'all' takes a plural noun ('all the cubes')")
        if plural and superlative:
            raise _bad(p, "a superlative picks one object: use a singular noun")
        if det == "all":
            raise _bad(p, "say 'all the ...'")
        assert color is None or color in COLORS
        assert superlative is None or superlative in SUPERLATIVES
        return Description(det, plural, color, (kind, value), superlative, (), p.text, noun)
    if words == ["all"] and len(kids) == 1 and isinstance(kids[0], Description):
        inner = kids[0]
        if not inner.plural or inner.det != "the":
            raise _bad(p, "'all' takes 'the' and a plural noun ('all the red cubes')")
        return replace(inner, det="all", text=p.text)
    if not words and len(kids) == 2 and isinstance(kids[0], Description) and isinstance(kids[1], Relation):
        head = kids[0]
        if head.det == "all":
            raise _bad(p, "say 'all the cubes near the ball' as 'all' + 'the cubes near the ball'")
        return replace(head, relations=head.relations + (kids[1],), text=p.text)
    raise _bad(p, "an object phrase is 'the [superlative] [colour] noun', 'all the ...', or one with a PP")


def descriptions(actions: tuple[Action, ...] | list[Action]) -> list[Description]:
    """Every object description of a command, landmarks (of places and of relations) included, in order."""
    out: list[Description] = []

    def add(d: Description) -> None:
        out.append(d)
        for r in d.relations:
            if isinstance(r.landmark, Description):
                add(r.landmark)

    for a in actions:
        add(a.target)
        if isinstance(a, Place):
            add(a.landmark)
    return out
