"""The rule-based gold annotator: ``corpus/GUIDE.md`` as code.

`annotate(phrases, objects)` gives every phrase node of an instruction its Γ^P symbols (the perception the
phrase needs: necessary and sufficient to ground it) and its Γ^S symbols (what it grounds to in the scene,
with the scene's true object ids). It reads the scene's ground truth: it makes gold labels only, and models
never call it.

Γ^P is a function of the words and the tree alone (what perception must run does not depend on what is on the
table); Γ^S resolves the meaning in the scene (`lpmtool.corpus.resolve`) and raises `Unresolved` (a `BadInput`)
when an NP matches no object or several where one is meant.

Γ^P rules (GUIDE.md, "Perception"), for a description with colour c, class K and superlative s:

- identification: c + geometry g -> ``gd:g|cd:c``; c + label L -> ``ld:L|cd:c``; c + any -> ``cd:c``;
  label L -> ``ld:L``; geometry g -> ``gd:g``; "object(s)" -> nothing;
- the condition that identifies the description (for poses): ``cd:c`` if there is a colour (the cheap
  detector), else ``ld:L``, else ``gd:g``, else none (an independent pose);
- a positional superlative or a ``near`` relation needs positions of every candidate: ``pd:3dof|<condition>``;
  a size superlative needs oriented boxes: ``bd:oriented`` (an object's size is its own box's volume, which an
  axis-aligned box overstates for an object turned on the table; no conditional box family exists); ``on``/``in`` between
  objects need boxes and positions;
- a region PP -> ``rd:<region>``; a landmark -> its identification + ``pd:3dof|<condition>``;
- picking or moving an object -> ``pd:6dof|<condition>``.

A node's list is the union of its own needs and its children's lists, reduced to an equivalent minimal set:
``A`` is dropped when some ``pd:*|A`` is present (that symbol runs A on every object, and its positives are A's),
``pd:3dof|B`` when ``pd:6dof|B`` is, and ``A|B`` (A not a pose) when ``pd:*|B`` is present and A's family runs on
every object anyway (as an independent symbol or as the condition of another symbol). The root's list is the
perception configuration.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache

from lpmtool.corpus.guide import SUPERLATIVES
from lpmtool.corpus.meaning import Description, Meaning, Pick, Place, Region, Relation, interpret
from lpmtool.corpus.resolve import View, constraints, matches, referents, views_of
from lpmtool.language import Phrase, parse_phrases
from lpmtool.symbols import perceptual_space

PICK_POSE = "6dof"
LANDMARK_POSE = "3dof"
BOX = "bd:non_oriented"
SIZE_BOX = "bd:oriented"


@dataclass(frozen=True)
class Annotation:
    """The gold node maps of one instruction in one scene."""

    perceptual: dict[str, list[str]]
    task: dict[str, list[str]]

    @property
    def root_perceptual(self) -> list[str]:
        return self.perceptual["/"]

    @property
    def constraints(self) -> list[str]:
        return [s for s in self.task["/"] if s.startswith("constraint:")]


# -- Γ^P ---------------------------------------------------------------------------------------------------

@lru_cache(maxsize=1)
def _order() -> dict[str, int]:
    return {s.name: i for i, s in enumerate(perceptual_space())}


def reduce_symbols(symbols: Iterable[str]) -> list[str]:
    """The minimal equivalent configuration (see the module docstring), in Γ^P order."""
    s = set(symbols)
    conditions_of_poses = {x.split("|", 1)[1] for x in s if x.startswith("pd:") and "|" in x}
    # families whose element runs on every candidate: independents, and the condition of every A|B
    everywhere = {x.split(":", 1)[0] for x in s if "|" not in x}
    everywhere |= {x.split("|", 1)[1].split(":", 1)[0] for x in s if "|" in x}
    out = set()
    for x in s:
        if "|" not in x and x in conditions_of_poses:
            continue  # rule 1: pd:*|A runs A everywhere and has A's positives
        if x.startswith("pd:3dof") and ("pd:6dof" + x[len("pd:3dof"):]) in s:
            continue  # rule 2: a 6-DOF pose includes the position
        if "|" in x and not x.startswith("pd:"):
            element, cond = x.split("|", 1)
            if cond in conditions_of_poses and element.split(":", 1)[0] in everywhere:
                continue  # rule 3: B's positives are in Υ* via pd:*|B and A's property is computed everywhere
        out.add(x)
    order = _order()
    return sorted(out, key=lambda n: order[n])


def conditions(d: Description) -> list[str | None]:
    """The elements that identify a description's objects, to condition poses on (None = every object): the
    colour if said (the cheap detector), else the label (each label of "box"), else the geometry."""
    kind, value = d.cls
    if d.color is not None:
        return [f"cd:{d.color}"]
    if kind == "label":
        return [f"ld:{value}"]
    if kind == "labels":
        return [f"ld:{v}" for v in value]  # type: ignore[union-attr]
    if kind == "geometry":
        return [f"gd:{value}"]
    return [None]


def condition(d: Description) -> str | None:
    """The one identifying element of a description whose class is not a set of labels."""
    return conditions(d)[0]


def pose(d: Description, dof: str) -> list[str]:
    return [f"pd:{dof}" if c is None else f"pd:{dof}|{c}" for c in conditions(d)]


def identification(d: Description) -> list[str]:
    kind, value = d.cls
    fam = {"geometry": "gd", "label": "ld", "labels": "ld"}.get(kind)
    values = value if kind == "labels" else (value,)
    if d.color is not None:
        return [f"{fam}:{v}|cd:{d.color}" for v in values] if fam else [f"cd:{d.color}"]  # type: ignore[union-attr]
    return [f"{fam}:{v}" for v in values] if fam else []  # type: ignore[union-attr]


def _own_perceptual(m: Meaning, p: Phrase) -> list[str]:
    """What the phrase itself adds to its children's needs."""
    if isinstance(m, Region):
        return [f"rd:{m.value}"]
    if isinstance(m, Relation):
        if isinstance(m.landmark, Region):
            return [f"rd:{m.landmark.value}"]
        return pose(m.landmark, LANDMARK_POSE)  # (an NP's on/in adds boxes at the NP: a goal needs none)
    if isinstance(m, Description):
        if p.children and p.words == [("all", "DT")]:
            return []
        out = identification(m) if not p.children else []
        if m.superlative is not None:
            out += [SIZE_BOX] if SUPERLATIVES[m.superlative][0] == "volume" else pose(m, LANDMARK_POSE)
        if m.ordinal is not None:  # counted by position: every candidate's
            out += pose(m, LANDMARK_POSE)
        for rel in m.relations[-1:] if p.children else ():
            if not isinstance(rel.landmark, Region):
                out += pose(m.head, LANDMARK_POSE)
                if rel.relation in ("on", "in"):
                    out.append(BOX)
        return out
    if isinstance(m, tuple) and p.type == "VP" and p.words[0][0] in ("pick", "put"):
        return [s for a in m for s in pose(a.target, PICK_POSE)]
    return []


def perceptual_nodes(phrases: Phrase, meanings: dict[str, Meaning] | None = None, space: str = "full"
                     ) -> dict[str, list[str]]:
    """Γ^P of every node (independent of the scene), in the perceptual `space`."""
    meanings = meanings if meanings is not None else interpret(phrases, space)
    out: dict[str, list[str]] = {}

    def visit(p: Phrase) -> list[str]:
        below = [s for c in p.children for s in visit(c)]
        out[p.address] = reduce_symbols(below + _own_perceptual(meanings[p.address], p))
        return out[p.address]

    visit(phrases)
    return {a: out[a] for a in phrases.addresses()}


# -- Γ^S ---------------------------------------------------------------------------------------------------

def _objects(vs: Sequence[View]) -> list[str]:
    return [f"object:{v.id}" for v in vs]


def task_nodes(phrases: Phrase, views: Sequence[View], meanings: dict[str, Meaning] | None = None,
               space: str = "full") -> dict[str, list[str]]:
    """Γ^S of every node in a scene (`Unresolved` if the instruction does not resolve in it)."""
    meanings = meanings if meanings is not None else interpret(phrases, space)
    root_constraints = constraints(meanings["/"], views)  # type: ignore[arg-type]
    maximal = _maximal_nps(phrases)
    out: dict[str, list[str]] = {}
    for p in phrases.walk():
        m = meanings[p.address]
        if isinstance(m, Region):
            out[p.address] = [f"region:{m.value}"]
        elif isinstance(m, Relation):
            lm = m.landmark
            ground = [f"region:{lm.value}"] if isinstance(lm, Region) else _objects(referents(lm, views))
            out[p.address] = ground + [f"relation:{m.relation}"]
        elif isinstance(m, Description):
            found = referents(m, views) if p.address in maximal else matches(m, views)
            out[p.address] = _objects(found)
        elif isinstance(m, tuple):
            out[p.address] = constraints(m, views) if p.address != "/" else root_constraints
        else:
            out[p.address] = []
    return {a: out[a] for a in phrases.addresses()}


def _maximal_nps(phrases: Phrase) -> set[str]:
    """NP addresses that are not the inner NP of ``NP -> NP PP | NP SBAR | DT NP``."""
    inner = {c.address for p in phrases.walk() if p.type == "NP" for c in p.children if c.type == "NP"}
    return {p.address for p in phrases.walk() if p.type == "NP" and p.address not in inner}


# -- both ------------------------------------------------------------------------------------------------

def annotate(phrases: Phrase | str, objects: Iterable[object], space: str = "full") -> Annotation:
    """Gold Γ^P and Γ^S node maps of an instruction (text or phrase tree) in a scene (`TrueObject`s), in the
    perceptual `space` (``full``: nouns name their kinds; ``paper``: the paper's 124 symbols)."""
    if isinstance(phrases, str):
        phrases = parse_phrases(phrases, "extended")  # (a paper sentence gets its paper tree)
    meanings = interpret(phrases, space)
    views = objects if _are_views(objects) else views_of(objects, space)
    return Annotation(perceptual_nodes(phrases, meanings), task_nodes(phrases, list(views), meanings))


def _are_views(objects: Iterable[object]) -> bool:
    return isinstance(objects, list) and bool(objects) and all(isinstance(o, View) for o in objects)


__all__ = ["Annotation", "Pick", "Place", "annotate", "condition", "conditions", "identification", "perceptual_nodes", "pose",
           "reduce_symbols", "task_nodes"]
