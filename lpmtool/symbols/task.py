"""The task symbol space Γ^S (eq. 19) of the SG model, built from a world model's object ids.

Names are fixed by ARCHITECTURE.md: ``object:<id>``, ``label:<ld value>``, ``color:<cd value>``,
``geometry:<gd value>``, ``region:<left|right|center>``, ``relation:<...>``, and the planning constraints
``constraint:pick(<id>)`` and ``constraint:place(<id>,<near|in|on>,<id>)``, and a place at a region,
``constraint:place(<id>,<in|on>,region:<left|right|center>)`` ("put the ball in the middle"). The space grows with the number of
objects (linearly for objects and picks, quadratically for places): that is what makes SG inference on a small
adaptive world model faster.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from lpmtool.errors import BadInput, did_you_mean
from lpmtool.symbols.vocabulary import ALL_LABELS, COLORS, GEOMETRIES, REGIONS, RELATIONS

PLACE_RELATIONS = ("near", "in", "on")
KINDS = ("object", "label", "color", "geometry", "region", "relation", "constraint")

_PICK = re.compile(r"^constraint:pick\(([A-Za-z0-9_]+)\)$")
_PLACE = re.compile(r"^constraint:place\(([A-Za-z0-9_]+),(near|in|on),([A-Za-z0-9_]+|region:(?:left|right|center))\)$")


@dataclass(frozen=True)
class TaskSymbol:
    """A parsed task symbol: `kind`, `value` (object id, property value, relation or 'pick'/'place') and, for
    constraints, their `args` (object ids, and the relation for place)."""

    kind: str
    value: str
    args: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        if self.kind == "constraint":
            return f"constraint:{self.value}({','.join(self.args)})"
        return f"{self.kind}:{self.value}"

    @property
    def objects(self) -> tuple[str, ...]:
        """Object ids this symbol refers to."""
        if self.kind == "object":
            return (self.value,)
        if self.kind == "constraint":
            if self.value == "pick" or self.args[2].startswith("region:"):
                return (self.args[0],)
            return (self.args[0], self.args[2])
        return ()

    def renamed(self, rename: Callable[[str], str | None]) -> TaskSymbol | None:
        """This symbol with every object id it names replaced by ``rename(id)`` (world-model ids to true ids,
        or the reverse); None when `rename` gives None for one of them. Relations, regions and property symbols
        stay as they are.

        >>> parse_task_symbol("constraint:place(c1,near,c2)").renamed({"c1": "o3", "c2": "o1"}.get).name
        'constraint:place(o3,near,o1)'
        """
        if self.kind == "object":
            new = rename(self.value)
            return None if new is None else TaskSymbol("object", new)
        if self.kind != "constraint":
            return self
        args = list(self.args)
        for position in (0,) if self.value == "pick" or args[2].startswith("region:") else (0, 2):
            new = rename(args[position])
            if new is None:
                return None
            args[position] = new
        return TaskSymbol("constraint", self.value, tuple(args))


def constant_symbols() -> list[str]:
    """The part of Γ^S that does not depend on the world model."""
    return ([f"label:{v}" for v in ALL_LABELS] + [f"color:{v}" for v in COLORS]
            + [f"geometry:{v}" for v in GEOMETRIES] + [f"region:{v}" for v in REGIONS]
            + [f"relation:{v}" for v in RELATIONS])


def task_space(object_ids: Iterable[str]) -> list[str]:
    """Γ^S for a world model with these object ids, in a fixed order."""
    ids = list(object_ids)
    out = [f"object:{i}" for i in ids] + constant_symbols() + [f"constraint:pick({i})" for i in ids]
    out += [f"constraint:place({a},{r},{b})" for a in ids for r in PLACE_RELATIONS for b in ids if a != b]
    return out


def region_places(object_ids: Iterable[str]) -> list[str]:
    """The places at a region ("put the ball in the middle"): ``constraint:place(<id>,<in|on>,region:<r>)`` per
    object. Not part of `task_space` (the SG's symbol space, whose size the paper's timings measure); the
    reference semantics build them (`lpmtool.reference`), and an annotator may check them (the TUI lists them
    after `task_space`)."""
    return [f"constraint:place({i},{r},region:{g})" for i in object_ids for r in ("in", "on") for g in REGIONS]


def parse_task_symbol(name: str, object_ids: Iterable[str] | None = None) -> TaskSymbol:
    """Parse a task symbol; with `object_ids`, also check that every referenced object exists."""
    name = name.strip()
    m = _PICK.match(name)
    if m:
        sym = TaskSymbol("constraint", "pick", (m.group(1),))
    elif (m := _PLACE.match(name)) is not None:
        if m.group(3).startswith("region:") and m.group(2) == "near":
            raise BadInput(f"task symbol {name!r}: a place at a region is 'in' or 'on' it, not 'near'")
        sym = TaskSymbol("constraint", "place", (m.group(1), m.group(2), m.group(3)))
    else:
        kind, _, value = name.partition(":")
        if kind == "object" and re.fullmatch(r"[A-Za-z0-9_]+", value or ""):
            sym = TaskSymbol("object", value)
        elif name in set(constant_symbols()):
            sym = TaskSymbol(kind, value)
        else:
            raise BadInput(f"unknown task symbol {name!r}{did_you_mean(name, constant_symbols())}")
    if object_ids is not None:
        known = set(object_ids)
        for oid in sym.objects:
            if oid not in known:
                raise BadInput(f"task symbol {name!r} refers to object {oid!r}, which is not in the scene")
    return sym
