"""The simulator's ground truth of a rendered scene: for evaluators and the gold annotator, never for perception.

Kept apart from `lpmtool.observation.Observation` on purpose: `lpmtool.world.get_observation` returns pixels and
a camera only, and `get_ground_truth` this table. Fields follow docs/CONTRACTS.md.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

#: An object with fewer visible pixels than this (in its render: 640×480 up to the 100-object table) counts as occluded.
MIN_VISIBLE_PIXELS = 150


@dataclass(frozen=True)
class TrueObject:
    id: str  # "o1", ... as in the spec
    kind: str  # catalogue key (the 8 YCB labels, gear, cube, ball, cup)
    label: str | None  # ld value, None for gears, blocks, balls and cups
    color: str  # cd value
    geometry: str  # gd value
    position: tuple[float, float, float]  # settled box centre, world frame, metres
    orientation: tuple[float, float, float, float]  # settled quaternion x, y, z, w
    extent: tuple[float, float, float]  # box dimensions in the object's own frame, metres
    aabb: tuple[tuple[float, float, float], tuple[float, float, float]]  # world-axis box of the mesh (min, max)
    volume: float  # box volume, m³ (what "biggest"/"smallest" compare)
    region: str  # left | center | right: the table's y extent in thirds
    visible_pixels: int
    occluded: bool  # fewer than MIN_VISIBLE_PIXELS visible

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrueObject:
        return cls(**{**d, "position": tuple(d["position"]), "orientation": tuple(d["orientation"]),
                      "extent": tuple(d["extent"]), "aabb": (tuple(d["aabb"][0]), tuple(d["aabb"][1]))})


@dataclass(frozen=True)
class GroundTruth:
    scene_id: str
    instance_mask: np.ndarray  # (H, W) int32: index into `objects`, -1 = table, floor or background
    objects: list[TrueObject]

    def object(self, object_id: str) -> TrueObject:
        for o in self.objects:
            if o.id == object_id:
                return o
        raise KeyError(object_id)

    def pixel_centroid(self, index: int) -> tuple[float, float] | None:
        """(column, row) mean of the object's visible pixels, or None if it has none."""
        rows, cols = np.nonzero(self.instance_mask == index)
        if len(rows) == 0:
            return None
        return float(cols.mean()), float(rows.mean())


def region_of(y: float, table_width: float) -> str:
    """The table's y extent split in thirds: +y (the robot's left) is ``left``."""
    third = table_width / 6  # half of the middle third
    if y > third:
        return "left"
    if y < -third:
        return "right"
    return "center"
