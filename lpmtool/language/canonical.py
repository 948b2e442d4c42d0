"""The `extended` grammar's parse, rewritten into the paper's words: what the models read.

A person types "grab the cup", "put the cube next to the ball", "pick up cup", "put it in the orange cup"; the
paper's models know "pick up", "near", "the" and no pronoun. After parsing with the `extended` grammar, the tree
is rewritten (`canonical`) so that every construction the paper can say is said the paper's way:

- a word with a paper synonym (``grammar_extended.json``) becomes that word: place/move/set/drop -> put; next
  to/beside/by/close to -> near; on top of/onto -> on; into/inside -> in; one/thing/item -> object (and their
  plurals);
- ``VP -> VBT NP`` (grab/take/lift/get the cup) becomes ``VP -> VB PRT NP`` with "pick up";
- an NP without a determiner ("pick up cup", "red cube") gets "the";
- a pronoun NP ("it", "them") becomes a copy of its antecedent's NP: within the instruction, the target of the
  nearest command before it ("pick up the green cube on your right and put it near the soccer ball"); in its
  first command, the `antecedent` passed in (the conversation's last referent, `lpmtool.conversation`). A
  pronoun with neither is a `BadInput`. `Canonical.links` maps each copy's address to its antecedent's address
  (None: the previous instruction's), so that reference semantics can give the copy its antecedent's referents.

Constructions the paper cannot say (plurals of other nouns: "the gears"; a bare "bottle") keep their words.
A sentence in the paper's words is its own canonical form (tested on the corpus).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache

import nltk

from lpmtool.errors import BadInput
from lpmtool.language.phrase import address_of
from lpmtool.paths import DATA_DIR

SYNONYMS_PATH = DATA_DIR / "grammar_extended.json"


@dataclass(frozen=True)
class Rewrites:
    """The extended grammar's rewriting data (``grammar_extended.json``)."""

    pick_verbs: frozenset[str]
    words: dict[str, dict[str, str]]  # POS tag -> surface word -> paper word
    pronouns: frozenset[str]


@lru_cache(maxsize=1)
def rewrites() -> Rewrites:
    data = json.loads(SYNONYMS_PATH.read_text(encoding="utf-8"))
    return Rewrites(frozenset(data["pick_verbs"]), {k: dict(v) for k, v in data["words"].items()},
                    frozenset(data["pronouns"]))


@dataclass
class Canonical:
    """A canonical tree and, for each pronoun it replaced, the copy's address -> the antecedent's address."""

    tree: nltk.Tree
    links: dict[str, str | None] = field(default_factory=dict)


def _pre(tag: str, word: str) -> nltk.Tree:
    return nltk.Tree(tag, [word])


def _is_pre(t: object) -> bool:
    return isinstance(t, nltk.Tree) and len(t) == 1 and not isinstance(t[0], nltk.Tree)


def _is_command(t: nltk.Tree) -> bool:
    return t.label() == "VP" and _is_pre(t[0]) and t[0].label() in ("VB", "VBT")


def canonical(tree: nltk.Tree, antecedent: nltk.Tree | None = None) -> Canonical:
    """Rewrite an `extended` parse into the paper's words (see the module docstring).

    `antecedent`: the NP tree a pronoun of the first command refers to (the last referent of a conversation)."""
    rw = rewrites()
    links: dict[str, str | None] = {}
    last_target: list[tuple[nltk.Tree, tuple[int, ...]] | None] = [None]

    def np_of_command(vp: nltk.Tree) -> int | None:
        """The index of a command VP's target NP among its children."""
        return next((i for i, c in enumerate(vp) if isinstance(c, nltk.Tree) and c.label() == "NP"), None)

    def rewrite(t: nltk.Tree, pos: tuple[int, ...]) -> nltk.Tree:
        label = t.label()
        if _is_pre(t):
            word = t[0]
            return _pre(label, rw.words.get(label, {}).get(word, word))
        if label == "NP" and len(t) == 1 and _is_pre(t[0]) and t[0].label() == "PRP":
            pronoun = t[0][0]
            if pronoun not in rw.pronouns:
                raise BadInput(f"'{pronoun}' does not name an object by itself (say 'your left', 'your right')")
            if last_target[0] is not None:
                source, source_pos = last_target[0]
                links[address_of(pos)] = address_of(source_pos)
                return source.copy(deep=True)
            if antecedent is not None:
                links[address_of(pos)] = None
                return antecedent.copy(deep=True)
            raise BadInput(f"'{pronoun}' refers to nothing said before it: name the object "
                           "('pick up the red cube and put it near the ball')")
        kids = list(t)
        if label == "VP" and _is_pre(kids[0]) and kids[0].label() == "VBT":
            # grab X -> pick up X (the canonical tree's positions: VB, PRT, NP)
            kids = [_pre("VB", "pick"), nltk.Tree("PRT", [_pre("RP", "up")]), *kids[1:]]
            t = nltk.Tree("VP", kids)
        if label == "NP" and all(_is_pre(c) for c in kids) and kids[0].label() not in ("DT", "PRP"):
            kids = [_pre("DT", "the"), *kids]
        out: list[object] = []
        for i, c in enumerate(kids):
            out.append(rewrite(c, pos + (i,)) if isinstance(c, nltk.Tree) else c)
        new = nltk.Tree(label, out)
        if _is_command(new):
            i = np_of_command(new)
            if i is not None:
                # set after the children, so a pronoun inside this command refers to the previous command's
                last_target[0] = (new[i], pos + (i,))
        return new

    return Canonical(rewrite(tree, ()), links)
