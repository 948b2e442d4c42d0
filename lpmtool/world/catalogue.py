"""The object catalogue: what kinds of object the table-top world holds (data in ``lpmtool/data/catalogue.json``).

Each kind has a label (an ``ld`` value, or None for gears, blocks, balls and cups), the colours an instance may
take (the YCB objects have one: their dominant colour), a geometry family (``gd`` value), a resting size in
metres and the names of its mesh builder and texture painter. The catalogue is data so that adding a kind or
retuning a colour never touches code; this module only loads and checks it.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

from lpmtool.paths import DATA_DIR
from lpmtool.symbols.vocabulary import COLORS, GEOMETRIES, LABELS

CATALOGUE_PATH = DATA_DIR / "catalogue.json"


@dataclass(frozen=True)
class Kind:
    """One catalogue entry (see the module docstring)."""

    name: str
    label: str | None
    geometry: str
    colors: tuple[str, ...]
    shape: str  # mesh builder: box, revolution, sphere, gear, cup
    size: tuple[float, float, float]  # x, y, z extent at scale 1, before yaw
    mass: float
    texture: str  # painter name in lpmtool.world.textures
    scale_range: tuple[float, float]
    params: dict[str, Any] = field(default_factory=dict, compare=False)  # shape-specific (profile, teeth, ...)

    @property
    def default_color(self) -> str:
        return self.colors[0]

    @property
    def is_ycb(self) -> bool:
        return self.label is not None


@dataclass(frozen=True)
class Catalogue:
    kinds: dict[str, Kind]
    palette: dict[str, tuple[int, int, int]]
    table: dict[str, Any]
    floor: dict[str, Any]
    digest: str  # sha256 of the catalogue file: part of every render's cache key

    def kind(self, name: str) -> Kind:
        return self.kinds[name]


_BASE_KEYS = {"label", "geometry", "colors", "shape", "size", "mass", "texture", "scale_range"}


@lru_cache(maxsize=1)
def catalogue() -> Catalogue:
    """The catalogue, loaded once and checked against the vocabularies of `lpmtool.symbols.vocabulary`."""
    raw_bytes = CATALOGUE_PATH.read_bytes()
    raw = json.loads(raw_bytes)
    palette = {name: tuple(int(c) for c in rgb) for name, rgb in raw["palette"].items()}
    if set(palette) != set(COLORS):
        raise ValueError(f"{CATALOGUE_PATH}: palette must name exactly the colours {COLORS}")
    kinds: dict[str, Kind] = {}
    for name, entry in raw["kinds"].items():
        if entry["label"] is not None and entry["label"] not in LABELS:
            raise ValueError(f"{CATALOGUE_PATH}: kinds.{name}.label: unknown label {entry['label']!r}")
        if entry["geometry"] not in GEOMETRIES:
            raise ValueError(f"{CATALOGUE_PATH}: kinds.{name}.geometry: unknown {entry['geometry']!r}")
        if not set(entry["colors"]) <= set(COLORS):
            raise ValueError(f"{CATALOGUE_PATH}: kinds.{name}.colors: unknown colour in {entry['colors']}")
        kinds[name] = Kind(
            name=name, label=entry["label"], geometry=entry["geometry"], colors=tuple(entry["colors"]),
            shape=entry["shape"], size=tuple(float(s) for s in entry["size"]), mass=float(entry["mass"]),
            texture=entry["texture"], scale_range=tuple(float(s) for s in entry["scale_range"]),
            params={k: v for k, v in entry.items() if k not in _BASE_KEYS},
        )
    missing = set(LABELS) - {k.label for k in kinds.values()}
    if missing:
        raise ValueError(f"{CATALOGUE_PATH}: no kind for the labels {sorted(missing)}")
    return Catalogue(kinds=kinds, palette=palette, table=raw["table"], floor=raw["floor"],
                     digest=hashlib.sha256(raw_bytes).hexdigest())


def kind_names() -> tuple[str, ...]:
    """Every kind, YCB classes first (catalogue order)."""
    return tuple(catalogue().kinds)
