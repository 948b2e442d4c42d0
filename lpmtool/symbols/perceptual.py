"""The perceptual symbol space Γ^P (eq. 9–18), in two sizes.

``full`` (the default): 28 independent and 132 conditionally dependent symbols, 160 in all: the paper's label
family plus the object kinds ``ld:{cup,gear,cube,ball}``, so that "cup" means a cup, not any cylinder.
``paper``: the paper's 24 independent and 100 conditional symbols, 124 in all, kept for the paper-protocol
tables. Every function that depends on the size takes ``space``; names never change between the two.

Names are fixed by ARCHITECTURE.md: an element is ``<family>:<value>`` (``cd:blue``, ``gd:sphere``,
``ld:crackers_box``, ``bd:oriented``, ``rd:left``, ``pd:6dof``); a conditional symbol ``A|B`` means "run element
A only on the candidates that element B classified positive". Exactly five conditional families exist:
``gd|cd``, ``ld|cd``, ``pd|cd``, ``pd|gd``, ``pd|ld``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

from lpmtool.errors import BadInput, did_you_mean
from lpmtool.symbols.vocabulary import ALL_LABELS, BBOXES, COLORS, GEOMETRIES, LABELS, POSES, REGIONS, labels

#: family prefix -> (property name in the world model, values) in the full space (`families(space)`: either)
FAMILIES: dict[str, tuple[str, tuple[str, ...]]] = {
    "cd": ("color", COLORS),
    "gd": ("geometry", GEOMETRIES),
    "ld": ("label", ALL_LABELS),
    "bd": ("bbox", BBOXES),
    "rd": ("region", REGIONS),
    "pd": ("pose", POSES),
}
#: (element family, condition family) pairs allowed in ``A|B`` symbols (eq. 16).
CONDITIONAL_FAMILIES: tuple[tuple[str, str], ...] = (("gd", "cd"), ("ld", "cd"), ("pd", "cd"), ("pd", "gd"), ("pd", "ld"))


@dataclass(frozen=True, order=True)
class Element:
    """One perception element, e.g. ``cd:blue``."""

    family: str
    value: str

    @property
    def name(self) -> str:
        return f"{self.family}:{self.value}"

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True, order=True)
class PerceptualSymbol:
    """An independent symbol (``condition is None``) or a conditional one ``element|condition``."""

    element: Element
    condition: Element | None = None

    @property
    def name(self) -> str:
        return self.element.name if self.condition is None else f"{self.element.name}|{self.condition.name}"

    @property
    def family(self) -> str:
        """``cd`` for independents, ``pd|gd`` for conditionals."""
        return self.element.family if self.condition is None else f"{self.element.family}|{self.condition.family}"

    def elements(self) -> tuple[Element, ...]:
        return (self.element,) if self.condition is None else (self.condition, self.element)

    def __str__(self) -> str:
        return self.name


def families(space: str = "full") -> dict[str, tuple[str, tuple[str, ...]]]:
    """`FAMILIES` with the label values of `space`."""
    return {**FAMILIES, "ld": ("label", labels(space))}


assert LABELS == labels("paper")


def _elements(space: str) -> list[Element]:
    return [Element(f, v) for f, (_, values) in families(space).items() for v in values]


@lru_cache(maxsize=2)
def independent_symbols(space: str = "full") -> tuple[PerceptualSymbol, ...]:
    return tuple(PerceptualSymbol(e) for e in _elements(space))


@lru_cache(maxsize=2)
def conditional_symbols(space: str = "full") -> tuple[PerceptualSymbol, ...]:
    fams = families(space)
    out = []
    for fam, cond in CONDITIONAL_FAMILIES:
        for a in fams[fam][1]:
            for b in fams[cond][1]:
                out.append(PerceptualSymbol(Element(fam, a), Element(cond, b)))
    return tuple(out)


@lru_cache(maxsize=2)
def perceptual_space(space: str = "full") -> tuple[PerceptualSymbol, ...]:
    """All symbols of a space (160 full, 124 paper) in a fixed order: independents by family, then conditionals
    by family."""
    return independent_symbols(space) + conditional_symbols(space)


@lru_cache(maxsize=2)
def _by_name(space: str = "full") -> dict[str, PerceptualSymbol]:
    return {s.name: s for s in perceptual_space(space)}


def symbol_names(space: str = "full") -> list[str]:
    return [s.name for s in perceptual_space(space)]


def parse_symbol(name: str) -> PerceptualSymbol:
    """The symbol called `name`; `BadInput` naming the closest names, or the allowed families for bad pairs."""
    name = name.strip()
    sym = _by_name().get(name)
    if sym is not None:
        return sym
    if "|" in name:
        a, _, b = name.partition("|")
        fa, fb = a.split(":")[0], b.split(":")[0]
        if (fa, fb) not in CONDITIONAL_FAMILIES and fa in FAMILIES and fb in FAMILIES:
            allowed = ", ".join(f"{x}:*|{y}:*" for x, y in CONDITIONAL_FAMILIES)
            raise BadInput(f"conditional pair {name!r} is outside the five families ({allowed})")
    raise BadInput(f"unknown perceptual symbol {name!r}{did_you_mean(name, _by_name())}")


def parse_symbols(names: str | list[str]) -> list[PerceptualSymbol]:
    """Parse a comma-separated string or a list of names; duplicates dropped, order kept."""
    items = names.split(",") if isinstance(names, str) else list(names)
    out: dict[str, PerceptualSymbol] = {}
    for n in items:
        if n.strip():
            s = parse_symbol(n)
            out.setdefault(s.name, s)
    return list(out.values())


#: Families whose elements describe a candidate (its box, its region) without identifying it.
DESCRIBING_FAMILIES: frozenset[str] = frozenset({"bd", "rd"})


def selecting(symbols: Sequence[PerceptualSymbol]) -> list[PerceptualSymbol]:
    """The symbols of a configuration whose positives make up Υ*.

    Υ* holds the candidates the configuration found positive for the instruction's referents
    (ARCHITECTURE.md). Colour, geometry, label and pose symbols (and every conditional) identify referents. A
    box or region element describes the candidates it runs on: "the largest blue object" needs the boxes of the
    blue objects, not every boxed object in Υ*, and "the white ball on the left" needs the regions of the white
    balls. So `bd:*` and `rd:*` select only in a configuration with nothing else that selects (`rd:left` alone:
    the objects on the left; `bd:*` alone: every candidate). Their properties are still computed on every
    candidate and kept for every object of Υ*.
    """
    identifying = [s for s in symbols if s.condition is not None or s.element.family not in DESCRIBING_FAMILIES]
    return identifying or list(symbols)


def complete_configuration(space: str = "full") -> list[PerceptualSymbol]:
    """Every element on every candidate: the space's independent symbols (28 full, 24 paper; the baseline, T4)."""
    return list(independent_symbols(space))
