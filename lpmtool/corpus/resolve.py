"""Resolving meanings in a scene: which objects an NP denotes, which constraints a command means.

Works on `View`s, the properties of each object that are *known*: all of them for the ground truth
(`views_of`), only those a perception configuration computed for `lpmtool.corpus.sufficiency`. A property that
is not known never matches (the SG model cannot use what perception did not compute), and a superlative or a
relation whose measure is unknown for a candidate cannot be decided (`Unresolved`).

Definitions (corpus/GUIDE.md, docs/CONTRACTS.md "Frames"): left = +y, near the robot = small x; a noun's class
names its objects (cup, gear, cube/block: the kind's label; ball: a sphere; cylinder: a cylinder; box: a
crackers or pudding box; `guide.NOUNS`; in the paper's space a geometry class), a YCB label, or any object;
"A near B" = the distance between the centres of A and B on the table plane is at most `NEAR_M`;
"A on B" = A rests on B's top; "A in B" = A's centre is inside B's box; a region PP = the object's region.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from lpmtool.corpus.guide import NEAR_M, ON_M, SUPERLATIVES
from lpmtool.corpus.meaning import Action, Description, Pick, Place, Region, Relation
from lpmtool.errors import BadInput
from lpmtool.symbols.vocabulary import label_of

Box = tuple[tuple[float, float, float], tuple[float, float, float]]


class Unresolved(BadInput):
    """An NP denotes no object, several where one is meant, or cannot be decided with what is known."""


@dataclass(frozen=True)
class View:
    """What is known of one object (None = not known). `label` is an ld value or ``other``."""

    id: str
    color: str | None = None
    geometry: str | None = None
    label: str | None = None
    region: str | None = None
    position: tuple[float, float, float] | None = None
    pose6: bool = False  # a 6-DOF pose is known (what picking needs)
    volume: float | None = None
    aabb: Box | None = None


def views_of(objects: Iterable[object], space: str = "full") -> list[View]:
    """Full-knowledge views of ground-truth objects (anything with the `TrueObject` fields); labels as in the
    perceptual `space` (in the paper's, a cup's label is ``other``)."""
    out = []
    for o in objects:
        ext = tuple(o.extent)
        volume = float(ext[0] * ext[1] * ext[2])
        aabb = getattr(o, "aabb", None)
        out.append(View(id=str(o.id), color=o.color, geometry=o.geometry, label=label_of(o.label, getattr(o, "kind", ""), space),
                        region=o.region, position=tuple(float(v) for v in o.position), pose6=True,
                        volume=volume, aabb=(tuple(aabb[0]), tuple(aabb[1])) if aabb is not None else None))
    return out


def _ids(vs: Sequence[View]) -> str:
    return ", ".join(v.id for v in vs)


def class_match(d: Description, v: View) -> bool:
    kind, value = d.cls
    if d.color is not None and v.color != d.color:
        return False
    if kind == "geometry":
        return v.geometry == value
    if kind == "label":
        return v.label == value
    if kind == "labels":
        return v.label in value  # type: ignore[operator]
    return True


def measure(v: View, name: str) -> float | None:
    if name == "volume":
        return v.volume
    if v.position is None:
        return None
    return v.position[0] if name == "x" else v.position[1]


def planar_distance(a: View, b: View) -> float | None:
    if a.position is None or b.position is None:
        return None
    return math.hypot(a.position[0] - b.position[0], a.position[1] - b.position[1])


def holds(relation: str, a: View, b: View) -> bool | None:
    """Does `a relation b` hold (None = cannot be decided with what is known)?"""
    if a.id == b.id:
        return False
    if relation == "near":
        d = planar_distance(a, b)
        return None if d is None else d <= NEAR_M
    if a.aabb is None or b.aabb is None:
        return None
    (amin, amax), (bmin, bmax) = a.aabb, b.aabb
    cx, cy = (amin[0] + amax[0]) / 2, (amin[1] + amax[1]) / 2
    over = bmin[0] <= cx <= bmax[0] and bmin[1] <= cy <= bmax[1]
    if relation == "on":
        return over and abs(amin[2] - bmax[2]) <= ON_M
    cz = (amin[2] + amax[2]) / 2
    return over and bmin[2] <= cz <= bmax[2]  # "in"


def matches(d: Description, views: Sequence[View]) -> list[View]:
    """The objects an NP's words match, without the determiner's count check (what an inner NP grounds to)."""
    cands = [v for v in views if class_match(d, v)]
    for rel in d.relations:
        cands = _filter(cands, rel, views)
    if d.superlative is not None and cands:
        name, sign = SUPERLATIVES[d.superlative]
        values = [measure(v, name) for v in cands]
        if any(x is None for x in values):
            unknown = [v for v, x in zip(cands, values, strict=True) if x is None]
            raise Unresolved(f"{d.text!r}: {d.superlative} needs the {name} of {_ids(unknown)}, not known")
        scored = sorted(zip(values, cands, strict=True), key=lambda t: -sign * t[0])
        if len(scored) > 1 and math.isclose(scored[0][0], scored[1][0], rel_tol=1e-9, abs_tol=1e-9):
            raise Unresolved(f"{d.text!r}: {scored[0][1].id} and {scored[1][1].id} tie for {d.superlative}")
        cands = [scored[0][1]]
    if d.ordinal is not None and cands:
        index, side = d.ordinal
        unknown = [v for v in cands if v.position is None]
        if unknown:
            raise Unresolved(f"{d.text!r}: an ordinal needs the position of {_ids(unknown)}, not known")
        order = sorted(cands, key=lambda v: -v.position[1] if side == "left" else v.position[1])  # type: ignore[index]
        cands = [order[index - 1]] if index <= len(order) else []
    return cands


def _filter(cands: list[View], rel: Relation, views: Sequence[View]) -> list[View]:
    if isinstance(rel.landmark, Region):
        return [v for v in cands if v.region == rel.landmark.value]
    landmarks = referents(rel.landmark, views)
    if rel.relation in ("closest", "farthest"):  # a relational superlative: one of the candidates
        if len(landmarks) != 1:
            raise Unresolved(f"{rel.text!r}: a relational superlative needs one landmark, it matches "
                             f"{_ids(landmarks)}")
        others = [v for v in cands if v.id != landmarks[0].id]
        dist = [planar_distance(v, landmarks[0]) for v in others]
        if any(x is None for x in dist):
            raise Unresolved(f"{rel.text!r}: the distances to {landmarks[0].id} are not known")
        sign = 1 if rel.relation == "closest" else -1
        return [min(zip(dist, others, strict=True), key=lambda t: sign * t[0])[1]] if others else []
    out = []
    for v in cands:
        verdicts = [holds(rel.relation, v, lm) for lm in landmarks]
        if any(x is None for x in verdicts):
            raise Unresolved(f"{rel.text!r}: cannot tell whether {v.id} is {rel.relation} "
                             f"{_ids(landmarks)} with what is known")
        if any(verdicts):
            out.append(v)
    return out


def referents(d: Description, views: Sequence[View]) -> list[View]:
    """The objects an NP refers to: exactly one for 'the' + singular, at least one for plurals."""
    found = matches(d, views)
    if not found:
        raise Unresolved(f"{d.text!r} matches no object")
    if not d.plural and len(found) > 1:
        raise Unresolved(f"{d.text!r} is ambiguous: it matches {_ids(found)}")
    return found


def constraints(actions: Sequence[Action], views: Sequence[View]) -> list[str]:
    """The planning constraints of a command (Γ^S names with the views' ids), in the order said."""
    out: list[str] = []
    for a in actions:
        if isinstance(a, Pick):
            out += [f"constraint:pick({v.id})" for v in referents(a.target, views)]
        elif isinstance(a, Place):
            targets = referents(a.target, views)
            landmarks = referents(a.landmark, views)
            if len(landmarks) != 1:
                raise Unresolved(f"{a.landmark.text!r}: a place needs one landmark, it matches {_ids(landmarks)}")
            lm = landmarks[0]
            for v in targets:
                if v.id == lm.id:
                    raise Unresolved(f"{a.target.text!r} and {a.landmark.text!r} are the same object {v.id}")
                out.append(f"constraint:place({v.id},{a.relation},{lm.id})")
    return list(dict.fromkeys(out))
