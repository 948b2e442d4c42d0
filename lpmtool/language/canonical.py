"""The `extended` grammar's parse, rewritten into the paper's words: what the models read.

A person types "grab the cup", "put the cube next to the ball", "pick up cup", "put it in the orange cup"; the
paper's models know "pick up", "near", "the" and no pronoun. After parsing with the `extended` grammar, the tree
is rewritten (`canonical`) so that every construction the paper can say is said the paper's way:

- a word with a paper synonym (``grammar_extended.json``) becomes that word: place/move/set/drop -> put; next
  to/beside/by/close to -> near; on top of/onto -> on; into/inside -> in; one/thing/item -> object (and their
  plurals);
- a side said before a singular noun ("the left cup", "the right one") becomes the paper's superlative ("the
  leftmost cup", "the rightmost object"; ``side_adjectives``): of the cups, the one furthest left.
  "The cup on the left" stays the paper's region of the table;
- a name a person gives an object that the paper names otherwise (``names``: the bleach bottle, the mustard
  bottle, the chef can, the cracker box, the sugar box) becomes the catalogue's name (the bleach cleanser, the
  mustard sauce bottle, ...): the run of nouns at the end of a flat NP, when the table knows it whole;
- ``VP -> VBT NP`` (grab/take/lift/get the cup) becomes ``VP -> VB PRT NP`` with "pick up";
- an NP without a determiner ("pick up cup", "red cube") gets "the";
- a pronoun NP ("it", "them") becomes a copy of its antecedent's NP: within the instruction, the target of the
  nearest command before it that agrees in number ("it": a singular target, "them": a plural or "all" one; the
  nearest target of either number when none agrees) ("pick up the green cube on your right and put it near the
  soccer ball"); in its first command, the `antecedent` passed in (the conversation's last referent,
  `lpmtool.conversation`). A pronoun with neither is a `BadInput`. `Canonical.links` maps each copy's address to
  its antecedent's address (None: the previous instruction's), so that reference semantics can give the copy its
  antecedent's referents;
- an ordinal NP ("the second cube from the left", "the third gear": counted from the left unless "from the
  right" is said) reads as its NP without the ordinal ("the cube": the models ground it to every cube), and a
  relational superlative ("the cube closest to the cup", "the ball farthest from the can") as the same NP with
  "near" ("the cube near the cup": the same perception, positions of the cubes and the cup; the inner NP grounds to
  every cube). `Canonical.selections` records, per such NP address, which of those objects it means
  (`lpmtool.language.phrase.Selection`); the reference semantics (`lpmtool.reference`) choose it from the
  perceived positions. "Closest to you" / "farthest from you" are the paper's "nearest" / "farthest" (the robot's
  point of view): "the ball closest to you" -> "the nearest ball".

Constructions the paper cannot say (plurals of other nouns: "the gears"; a bare "bottle") keep their words.
A sentence in the paper's words is its own canonical form (tested on the corpus).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache

import nltk

from lpmtool.errors import BadInput
from lpmtool.language.phrase import Phrase, Selection, address_of, phrase_tree, position_of
from lpmtool.paths import DATA_DIR

SYNONYMS_PATH = DATA_DIR / "grammar_extended.json"


@dataclass(frozen=True)
class Rewrites:
    """The extended grammar's rewriting data (``grammar_extended.json``)."""

    pick_verbs: frozenset[str]
    words: dict[str, dict[str, str]]  # POS tag -> surface word -> paper word
    pronouns: frozenset[str]
    ordinals: dict[str, int] = field(default_factory=dict)  # "second" -> 2
    sides: dict[str, str] = field(default_factory=dict)  # "from the right" -> "right"
    relational: dict[str, str] = field(default_factory=dict)  # "closest to" -> "closest"
    robot_superlatives: dict[str, str] = field(default_factory=dict)  # closest (to you) -> the JJS "nearest"
    robot: str = "you"
    names: dict[tuple[str, ...], tuple[str, ...]] = field(default_factory=dict)  # ("bleach", "bottle") -> ...
    side_adjectives: dict[str, str] = field(default_factory=dict)  # "left" -> "leftmost": the left cup


@lru_cache(maxsize=1)
def rewrites() -> Rewrites:
    data = json.loads(SYNONYMS_PATH.read_text(encoding="utf-8"))
    return Rewrites(frozenset(data["pick_verbs"]), {k: dict(v) for k, v in data["words"].items()},
                    frozenset(data["pronouns"]), dict(data["ordinals"]), dict(data["sides"]),
                    dict(data["relational_superlatives"]), dict(data["robot_superlatives"]), data["robot"],
                    {tuple(k.split()): tuple(v.split()) for k, v in data["names"].items()}, dict(data["side_adjectives"]))


@dataclass
class Canonical:
    """A canonical tree; for each pronoun it replaced, the copy's address -> the antecedent's address; for each
    ordinal or relational superlative, its NP's address -> its `Selection`."""

    tree: nltk.Tree
    links: dict[str, str | None] = field(default_factory=dict)
    selections: dict[str, Selection] = field(default_factory=dict)

    def phrases(self) -> Phrase:
        """The phrase tree, its selections on the root."""
        return phrase_tree(self.tree, self.selections)


def _pre(tag: str, word: str) -> nltk.Tree:
    return nltk.Tree(tag, [word])


def _is_pre(t: object) -> bool:
    return isinstance(t, nltk.Tree) and len(t) == 1 and not isinstance(t[0], nltk.Tree)


def _is_command(t: nltk.Tree) -> bool:
    return t.label() == "VP" and _is_pre(t[0]) and t[0].label() in ("VB", "VBT")


def canonical(tree: nltk.Tree, antecedent: nltk.Tree | None = None) -> Canonical:
    """Rewrite an `extended` parse into the paper's words (see the module docstring).

    `antecedent`: the NP tree a pronoun of the first command refers to (the last referent of a conversation)."""
    r = _Rewriter(rewrites(), antecedent)
    out = r.rewrite(tree, ())
    for address, sel in r.selections.items():
        parent = out[position_of(address)[:-1]] if address != "/" else None
        if isinstance(parent, nltk.Tree) and parent.label() == "NP":
            raise BadInput(f"{sel.text!r} picks one object: it cannot take a further modifier "
                           "(say 'the second cube from the left', 'the cube closest to the cup' alone)")
    return Canonical(out, r.links, r.selections)


class _Rewriter:
    """One rewrite of a tree: the pronoun links, the selections and the command targets said so far."""

    def __init__(self, rw, antecedent: nltk.Tree | None) -> None:  # noqa: ANN001 - the rewrites() record
        self.rw = rw
        self.antecedent = antecedent
        self.links: dict[str, str | None] = {}
        self.selections: dict[str, Selection] = {}
        self.targets: list[tuple[nltk.Tree, tuple[int, ...]]] = []  # the command targets said so far, in order

    @staticmethod
    def np_of_command(vp: nltk.Tree) -> int | None:
        """The index of a command VP's target NP among its children."""
        return next((i for i, c in enumerate(vp) if isinstance(c, nltk.Tree) and c.label() == "NP"), None)

    def antecedent_of(self, pronoun: str) -> tuple[nltk.Tree, tuple[int, ...]] | None:
        if not self.targets:
            return None
        agreeing = [t for t in reversed(self.targets) if _is_plural(t[0]) == (pronoun == "them")]
        return agreeing[0] if agreeing else self.targets[-1]

    def pronoun(self, pronoun: str, pos: tuple[int, ...]) -> nltk.Tree:
        """The NP a pronoun stands for: an earlier command's target, else the conversation's antecedent."""
        rw = self.rw
        if pronoun == rw.robot:
            raise BadInput(f"'{pronoun}' is the robot, not an object: say 'the ball closest to {pronoun}'")
        if pronoun not in rw.pronouns:
            raise BadInput(f"'{pronoun}' does not name an object by itself (say 'your left', 'your right')")
        source = self.antecedent_of(pronoun)
        if source is not None:
            self.links[address_of(pos)] = address_of(source[1])
            return source[0].copy(deep=True)
        if self.antecedent is not None:
            self.links[address_of(pos)] = None
            return self.antecedent.copy(deep=True)
        raise BadInput(f"'{pronoun}' refers to nothing said before it: name the object "
                       "('pick up the red cube and put it near the ball')")

    def rewrite(self, t: nltk.Tree, pos: tuple[int, ...]) -> nltk.Tree:
        rw, selections = self.rw, self.selections
        label = t.label()
        if _is_pre(t):
            word = t[0]
            if label == "IN" and word in rw.relational:
                raise BadInput(f"'{word}' compares the objects of a noun phrase: say it after one "
                               f"('the cube {word} the cup')")
            return _pre(label, rw.words.get(label, {}).get(word, word))
        if label == "NP" and len(t) == 1 and _is_pre(t[0]) and t[0].label() == "PRP":
            return self.pronoun(t[0][0], pos)
        kids = list(t)
        if label == "NP" and any(_is_pre(c) and c.label() == "ORD" for c in kids):
            ordinal = next(c[0] for c in kids if _is_pre(c) and c.label() == "ORD")
            side = next((rw.sides[c[0]] for c in kids if _is_pre(c) and c.label() == "SIDE"), "left")
            selections[address_of(pos)] = Selection("ordinal", " ".join(t.leaves()), rw.ordinals[ordinal], side)
            kids = [c for c in kids if not (_is_pre(c) and c.label() in ("ORD", "SIDE"))]
        relational = _relational_pp(t, rw)
        if relational is not None:
            pp_i, word, landmark_i = relational
            head, landmark = kids[0], kids[pp_i][landmark_i]
            if _is_pronoun(landmark, rw.robot):  # the ball closest to you: the nearest ball
                return self.rewrite(_with_superlative(head, rw.robot_superlatives[rw.relational[word]]), pos)
            selections[address_of(pos)] = Selection(rw.relational[word], " ".join(t.leaves()),
                                                    inner=address_of(pos + (0,)),
                                                    landmark=address_of(pos + (pp_i, landmark_i)))
            pp = kids[pp_i]
            kids[pp_i] = nltk.Tree(pp.label(), [_pre("IN", "near") if _is_pre(c) and c.label() == "IN" else c
                                                for c in pp])
        if label == "VP" and _is_pre(kids[0]) and kids[0].label() == "VBT":
            # grab X -> pick up X (the canonical tree's positions: VB, PRT, NP)
            kids = [_pre("VB", "pick"), nltk.Tree("PRT", [_pre("RP", "up")]), *kids[1:]]
            t = nltk.Tree("VP", kids)
        if label == "NP" and all(_is_pre(c) for c in kids) and kids[0].label() not in ("DT", "PRP"):
            kids = [_pre("DT", "the"), *kids]
        if label == "NP" and all(_is_pre(c) for c in kids):
            kids = _renamed(_sided(kids, rw.side_adjectives), rw.names)
        out: list[object] = []
        for i, c in enumerate(kids):
            out.append(self.rewrite(c, pos + (i,)) if isinstance(c, nltk.Tree) else c)
        new = nltk.Tree(label, out)
        if _is_command(new):
            i = self.np_of_command(new)
            if i is not None:
                # after the children, so a pronoun inside this command refers to an earlier command's target
                self.targets.append((new[i], pos + (i,)))
        return new


def _sided(kids: list[nltk.Tree], side_adjectives: dict[str, str]) -> list[nltk.Tree]:
    """A flat NP of a side and one singular noun ("the left cup"; the extended grammar has no "the left green
    cup") with the side as the paper's superlative after the determiner ("the leftmost cup"); any other NP as it
    is ("the left", "the left bleach bottle": the paper has no superlative of a two-word name)."""
    start = len(kids)
    while start > 0 and kids[start - 1].label() == "NN":
        start -= 1
    if (start != len(kids) - 2 or kids[start][0] not in side_adjectives or kids[0].label() != "DT"
            or [c.label() for c in kids[1:start]] not in ([], ["JJ"])):
        return kids  # (the superlative NPs the paper can say: DT JJS NN, DT JJS JJ NN)
    return [kids[0], _pre("JJS", side_adjectives[kids[start][0]]), *kids[1:start], *kids[start + 1:]]


def _renamed(kids: list[nltk.Tree], names: dict[tuple[str, ...], tuple[str, ...]]) -> list[nltk.Tree]:
    """A flat NP's preterminals with the nouns at its end renamed (NN) where `names` knows them all together
    ("the white mustard bottle"; "the mustard sauce bottle" is already the catalogue's name and stays)."""
    start = len(kids)
    while start > 0 and kids[start - 1].label() == "NN":
        start -= 1
    words = tuple(c[0] for c in kids[start:])
    return [*kids[:start], *(_pre("NN", w) for w in names[words])] if words in names else kids


def _is_plural(np_tree: nltk.Tree) -> bool:
    """An NP that refers to every match: its noun is plural, or it says "all"."""
    leaf = np_tree
    while len(leaf) and isinstance(leaf[0], nltk.Tree) and leaf[0].label() == "NP":
        leaf = leaf[0]
    if any(_is_pre(c) and c[0] == "all" for c in np_tree):
        return True
    tags = [c.label() for c in leaf if _is_pre(c)]
    return bool(tags) and tags[-1] == "NNS"


def _is_pronoun(t: object, word: str) -> bool:
    return (isinstance(t, nltk.Tree) and t.label() == "NP" and len(t) == 1 and _is_pre(t[0])
            and t[0].label() == "PRP" and t[0][0] == word)


def _relational_pp(t: nltk.Tree, rw: Rewrites) -> tuple[int, str, int] | None:
    """For ``NP -> NP PP`` whose preposition is a relational superlative: (the PP's index, the preposition, the
    landmark NP's index in the PP); None otherwise."""
    if t.label() != "NP" or len(t) != 2 or not all(isinstance(c, nltk.Tree) for c in t):
        return None
    head, pp = t
    if head.label() != "NP" or pp.label() != "PP" or not _is_pre(pp[0]) or pp[0].label() != "IN":
        return None
    word = pp[0][0]
    if word not in rw.relational:
        return None
    landmark_i = next(i for i, c in enumerate(pp) if isinstance(c, nltk.Tree) and c.label() == "NP")
    return 1, word, landmark_i


def _with_superlative(head: nltk.Tree, superlative: str) -> nltk.Tree:
    """A flat NP with the superlative after its determiner ("the red ball" -> "the nearest red ball")."""
    kids = list(head)
    if not all(_is_pre(c) for c in kids) or any(c.label() in ("JJS", "ORD") for c in kids):
        raise BadInput(f"'{' '.join(head.leaves())}' cannot take a second superlative: say 'the ball closest "
                       "to you'")
    if kids[0].label() != "DT":
        kids = [_pre("DT", "the"), *kids]
    return nltk.Tree("NP", [kids[0], _pre("JJS", superlative), *kids[1:]])

