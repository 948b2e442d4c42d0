"""Symmetry-aware 6-DOF pose errors of perceived objects against the simulator's ground truth.

For each perceived object with an ``orientation`` matched to a true object:

- ``translation_mm``: distance between the perceived position and the true body centre (3-D);
- ``rotation_deg``: the geodesic angle between the perceived and the true rotation, minimised over the true
  kind's symmetries (`lpmtool.perception.shape_models`: a box's four half-turns, a can's flip); for bodies of
  revolution, cups and gears only the axis is compared (rotation about it is not observable); balls have no
  rotation error (they count in translation only);
- ``add_s_mm``: ADD-S, the mean distance from each point of the true kind's model placed at the perceived pose to
  the nearest point of the model at the true pose (symmetric objects are not penalised for an equivalent pose).

Summaries give ``median``, ``p90`` and ``n``, overall and per label (the true YCB label, or the kind for gears,
blocks, balls and cups).
"""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np

from lpmtool.perception.shape_models import library


def quaternion_matrix(q) -> np.ndarray:
    x, y, z, w = (float(v) for v in q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _angle(r: np.ndarray) -> float:
    return math.degrees(math.acos(float(np.clip((np.trace(r) - 1) / 2, -1.0, 1.0))))


def rotation_error_deg(perceived_q, true_q, kind: str) -> float | None:
    """Angle between two rotations of a `kind` object modulo its symmetries (None for balls)."""
    model = library()[kind]
    if model.spherical:
        return None
    rp, rt = quaternion_matrix(perceived_q), quaternion_matrix(true_q)
    if model.axial:
        cos = float(np.clip(rp[:, 2] @ rt[:, 2], -1.0, 1.0))
        flips = any(s[2, 2] < 0 for s in model.symmetries)
        angle = math.degrees(math.acos(cos))
        return min(angle, 180.0 - angle) if flips else angle
    return min(_angle(rp.T @ rt @ s) for s in model.symmetries)


def rotation_error_rad(perceived_q, true_object) -> float | None:
    """`rotation_error_deg` against a true object, in radians (the ``pd:6dof`` accuracy criterion)."""
    deg = rotation_error_deg(perceived_q, true_object.orientation, true_object.kind)
    return None if deg is None else math.radians(deg)


def add_s_mm(perceived_position, perceived_q, true_object) -> float:
    """ADD-S of the true kind's model (at the true scale) between the perceived and the true pose, in mm."""
    from scipy.spatial import cKDTree

    model = library()[true_object.kind]
    scale = float(np.median(np.asarray(true_object.extent) / model.extent))
    pts = model.points[::3] * scale
    at_true = pts @ quaternion_matrix(true_object.orientation).T + np.asarray(true_object.position)
    at_est = pts @ quaternion_matrix(perceived_q).T + np.asarray(perceived_position, float)
    return float(cKDTree(at_true).query(at_est)[0].mean() * 1000)


def _summary(values: list[float]) -> dict:
    if not values:
        return {"median": None, "p90": None, "n": 0}
    v = np.asarray(values, float)
    return {"median": round(float(np.median(v)), 3), "p90": round(float(np.percentile(v, 90)), 3), "n": len(v)}


class PoseErrors:
    """Collects per-object pose errors; `summary()` is the ``pose`` section of ``perception eval --json``."""

    def __init__(self) -> None:
        self.rows: list[dict] = []

    def add(self, obj, true_object) -> None:
        """Score one perceived object (with ``position`` and ``orientation``) against its true object."""
        q, pos = obj.get("orientation"), obj.get("position")
        if q is None or pos is None:
            return
        t = true_object
        self.rows.append({
            "label": t.label or t.kind, "model": obj.get("pose_model"),
            "translation_mm": float(np.linalg.norm(np.asarray(pos, float) - np.asarray(t.position)) * 1000),
            "rotation_deg": rotation_error_deg(q, t.orientation, t.kind),
            "add_s_mm": add_s_mm(pos, q, t)})

    def summary(self) -> dict:
        def block(rows: list[dict]) -> dict:
            return {k: _summary([r[k] for r in rows if r[k] is not None])
                    for k in ("translation_mm", "rotation_deg", "add_s_mm")}

        by_label: dict[str, list[dict]] = defaultdict(list)
        for r in self.rows:
            by_label[r["label"]].append(r)
        wrong_model = sum(1 for r in self.rows if r["model"] is not None and r["model"] != r["label"])
        return {**block(self.rows), "per_label": {k: block(v) for k, v in sorted(by_label.items())},
                "other_model_registered": wrong_model}
