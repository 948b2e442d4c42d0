"""The world-model seam: what perception produces and the SG model (and the TUI) consume. Plain, typed data.

A `WorldModel` holds perceived objects (segmentation candidates). Every property is optional: an adaptive
configuration computes only some properties for some objects, and `provenance` says which perceptual symbol
computed each property. Positions and boxes are in the world/robot frame of `lpmtool.observation`.

Property keys (the only ones): ``color``, ``geometry``, ``label`` (str values from `lpmtool.symbols.vocabulary`;
``label`` may be ``"other"``), ``region`` (``left|right|center``), ``position`` (3-vector, from ``pd:3dof`` or
``pd:6dof``), ``orientation`` (quaternion x,y,z,w, from ``pd:6dof``), ``aabb`` (min, max corners, from
``bd:non_oriented``), ``obb`` (center, extent, 3×3 rotation, from ``bd:oriented``), ``pose_model`` and
``model_extent`` (the registered catalogue kind and its box's extent, from ``pd:6dof``); and the scores behind the
discrete ones: ``color_scores``, ``geometry_scores``, ``label_scores`` (dict value -> score in [0, 1]).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

PROPERTY_KEYS = ("color", "geometry", "label", "region", "position", "orientation", "aabb", "obb", "pose_model",
                 "model_extent", "color_scores", "geometry_scores", "label_scores")


@dataclass
class PerceivedObject:
    id: str  # world-model id, e.g. "c4"; stable for a given observation (same segmentation -> same ids)
    properties: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, str] = field(default_factory=dict)  # property -> perceptual symbol that computed it
    # Perception internals kept for crops and matching (not serialised): flat pixel indices and 3-D points.
    pixels: np.ndarray | None = field(default=None, repr=False, compare=False)
    points: np.ndarray | None = field(default=None, repr=False, compare=False)

    def get(self, key: str, default: Any = None) -> Any:
        return self.properties.get(key, default)

    def has(self, key: str) -> bool:
        return key in self.properties

    @property
    def size(self) -> float | None:
        """Volume in m³: the registered model's box (``model_extent``, from a good ``pd:6dof`` registration: the
        full object, hidden parts included), else the box of the visible points, ``obb`` or ``aabb`` (whichever
        was computed), else None."""
        if "model_extent" in self.properties:
            return float(np.prod(np.asarray(self.properties["model_extent"])))
        if "obb" in self.properties:
            return float(np.prod(np.asarray(self.properties["obb"][1])))
        if "aabb" in self.properties:
            lo, hi = (np.asarray(v) for v in self.properties["aabb"])
            return float(np.prod(hi - lo))
        return None

    def to_dict(self) -> dict[str, Any]:
        return {"id": self.id, "properties": _jsonable(self.properties), "provenance": dict(self.provenance)}


@dataclass
class WorldModel:
    scene_id: str
    objects: list[PerceivedObject]
    configuration: list[str]  # perceptual symbol names that were executed ("complete" = the 24 independents)
    timings: dict[str, float] = field(default_factory=dict)  # seconds: total_s, segmentation_s, per element
    candidates: int = 0  # candidates found by segmentation (Υ* may keep fewer)
    #: (unit or ``prep:<preparation>``, candidates, seconds) of each batch the pipeline ran, in order: the
    #: samples `lpmtool.experiments.bounds` fits each unit's fixed cost per call and cost per candidate from
    unit_calls: list[tuple[str, int, float]] = field(default_factory=list, repr=False, compare=False)
    #: perception's state for the ``pd:6dof`` it deferred (`Pipeline.perceive(defer_6dof=True)`), which
    #: `Pipeline.pose_objects` runs after grounding on the objects the constraints name; None when nothing waits
    deferred: Any = field(default=None, repr=False, compare=False)

    def object(self, object_id: str) -> PerceivedObject:
        for o in self.objects:
            if o.id == object_id:
                return o
        raise KeyError(object_id)

    @property
    def ids(self) -> list[str]:
        return [o.id for o in self.objects]

    def to_dict(self) -> dict[str, Any]:
        return {
            "scene": self.scene_id,
            "configuration": list(self.configuration),
            "candidates": self.candidates,
            "objects": [o.to_dict() for o in self.objects],
            "timings": dict(self.timings),
        }


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return np.round(v.astype(float), 5).tolist()
    if isinstance(v, (np.floating, float)):
        return round(float(v), 5)
    if isinstance(v, np.integer):
        return int(v)
    return v
