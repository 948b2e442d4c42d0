"""Score the perception elements against ground truth, per symbol and per family, over scenes.

Every scene is perceived in complete mode (every independent element on every candidate: 28 in the full space, 24 in the paper's); each candidate matched to a
visible true object (`matching.match_objects`) is one test case per element family:

- colour, geometry, label, region: the predicted value against the true one (a true label of None is
  ``other``); per value ``v`` precision and recall of "is v", and the family's accuracy;
- ``bd:non_oriented``: correct when the 3-D IoU of the box with the true world-axis box is at least
  `BOX_IOU`; ``bd:oriented``: the same with the true oriented box (both upright: rotated-rectangle overlap ×
  height overlap);
- ``pd:3dof``: correct when the position is within `POSITION_TOL` of the true centre (on the table plane);
  ``pd:6dof``: that, and for boxes the yaw within `YAW_TOL` (modulo the box's symmetry; round objects have no
  yaw to get wrong).
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field

import cv2
import numpy as np

from lpmtool.evaluation.matching import MIN_VISIBLE, SegmentationScore, match_objects, score_segmentation
from lpmtool.evaluation.pose import PoseErrors, rotation_error_rad
from lpmtool.rotations import quaternion_matrix
from lpmtool.symbols.vocabulary import ALL_LABELS, COLORS, GEOMETRIES, OTHER_LABEL, REGIONS, label_of

BOX_IOU = 0.5
POSITION_TOL = 0.03
YAW_TOL = math.radians(15)
DISCRETE = {"color": ("cd", COLORS), "geometry": ("gd", GEOMETRIES), "label": ("ld", (*ALL_LABELS, OTHER_LABEL)),
            "region": ("rd", REGIONS)}


def upright_true_box(t) -> tuple[np.ndarray, np.ndarray, float]:
    """(centre, (sx, sy, sz), yaw) of the true box, taking the object axis nearest to vertical as its z."""
    rot = quaternion_matrix(t.orientation)
    ext = np.asarray(t.extent, dtype=float)
    up = int(np.argmax(np.abs(rot[2])))
    horiz = [i for i in range(3) if i != up]
    a, b = horiz
    yaw = math.atan2(rot[1, a], rot[0, a])
    return np.asarray(t.position, dtype=float), np.array([ext[a], ext[b], ext[up]]), yaw


def _rect_area_overlap(c1, e1, yaw1, c2, e2, yaw2) -> float:
    r1 = ((float(c1[0]), float(c1[1])), (float(e1[0]), float(e1[1])), math.degrees(yaw1))
    r2 = ((float(c2[0]), float(c2[1])), (float(e2[0]), float(e2[1])), math.degrees(yaw2))
    kind, pts = cv2.rotatedRectangleIntersection(r1, r2)
    if kind == cv2.INTERSECT_NONE or pts is None or len(pts) < 3:
        return 0.0
    return float(cv2.contourArea(cv2.convexHull(pts)))


def _z_overlap(lo1, hi1, lo2, hi2) -> float:
    return max(0.0, min(hi1, hi2) - max(lo1, lo2))


def aabb_iou(box, t) -> float:
    lo1, hi1 = (np.asarray(v, float) for v in box)
    lo2, hi2 = (np.asarray(v, float) for v in t.aabb)
    inter = np.prod(np.clip(np.minimum(hi1, hi2) - np.maximum(lo1, lo2), 0, None))
    union = np.prod(hi1 - lo1) + np.prod(hi2 - lo2) - inter
    return float(inter / union) if union > 0 else 0.0


def obb_iou(obb, t) -> float:
    centre, ext, rot = (np.asarray(v, float) for v in obb)
    yaw = math.atan2(rot[1, 0], rot[0, 0])
    tc, te, tyaw = upright_true_box(t)
    area = _rect_area_overlap(centre, ext, yaw, tc, te, tyaw)
    height = _z_overlap(centre[2] - ext[2] / 2, centre[2] + ext[2] / 2, tc[2] - te[2] / 2, tc[2] + te[2] / 2)
    inter = area * height
    union = float(np.prod(ext) + np.prod(te) - inter)
    return inter / union if union > 0 else 0.0


def yaw_error(quat, t) -> float | None:
    """Yaw error modulo the true box's symmetry (None for round objects: no yaw to compare)."""
    if t.geometry != "cuboid":
        return None
    _, te, tyaw = upright_true_box(t)
    yaw = 2 * math.atan2(quat[2], quat[3])
    period = math.pi / 2 if min(te[0], te[1]) / max(te[0], te[1]) > 0.9 else math.pi
    if te[1] > te[0]:  # compare the major horizontal axis
        tyaw += math.pi / 2
    d = (yaw - tyaw) % period
    return min(d, period - d)


@dataclass
class PerceptionScores:
    """Per-symbol and per-family scores plus segmentation figures."""

    cases: dict[str, list[tuple]] = field(default_factory=lambda: defaultdict(list))  # family -> (pred, true)
    correct: dict[str, list[bool]] = field(default_factory=lambda: defaultdict(list))  # element -> correct?
    metrics: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    segmentation: SegmentationScore = field(default_factory=SegmentationScore)
    pose: PoseErrors = field(default_factory=PoseErrors)  # symmetry-aware 6-DOF errors (evaluation/pose.py)
    scenes: list[dict] = field(default_factory=list)

    def add_scene(self, world_model, ground_truth, camera=None) -> None:
        """Score one complete world model; with the observation's `camera` the poses get BOP's MSPD too."""
        matches = match_objects(world_model, ground_truth)
        seg = score_segmentation(world_model, ground_truth, scene=world_model.scene_id)
        self.segmentation += seg
        truth = {t.id: t for t in ground_truth.objects if t.visible_pixels >= MIN_VISIBLE}
        wrong = []
        for obj in world_model.objects:
            t = truth.get(matches.get(obj.id, ""))
            if t is None:
                continue
            true_values = {"color": t.color, "geometry": t.geometry, "label": label_of(t.label, t.kind),
                           "region": t.region}
            for prop, value in true_values.items():
                if obj.has(prop):
                    self.cases[prop].append((obj.get(prop), value))
                    if obj.get(prop) != value:
                        wrong.append(f"{obj.id}={t.id}({t.kind}) {prop}: {obj.get(prop)} != {value}")
            if obj.has("aabb"):
                iou = aabb_iou(obj.get("aabb"), t)
                self.metrics["bd:non_oriented iou"].append(iou)
                self.correct["bd:non_oriented"].append(iou >= BOX_IOU)
            if obj.has("obb"):
                iou = obb_iou(obj.get("obb"), t)
                self.metrics["bd:oriented iou"].append(iou)
                self.correct["bd:oriented"].append(iou >= BOX_IOU)
            if obj.has("orientation"):
                self.pose.add(obj, t, camera)
            if obj.has("position"):
                err = float(np.linalg.norm(np.asarray(obj.get("position"))[:2] - np.asarray(t.position)[:2]))
                who = obj.provenance.get("position", "")
                key = "pd:6dof" if obj.has("orientation") else "pd:3dof"
                self.metrics[f"{key} position error m"].append(err)
                ok = err <= POSITION_TOL
                if obj.has("orientation"):
                    ye = yaw_error(obj.get("orientation"), t) if obj.get("pose_model") is None \
                        else rotation_error_rad(obj.get("orientation"), t)  # model-based: symmetry-aware
                    if ye is not None:
                        self.metrics["pd:6dof yaw error deg"].append(math.degrees(ye))
                        ok = ok and ye <= YAW_TOL
                self.correct[key].append(ok)
                del who
        posed = {matches[o.id] for o in world_model.objects if o.id in matches and o.has("orientation")}
        if any(o.has("orientation") for o in world_model.objects):
            self.pose.miss(sum(1 for tid in truth if tid not in posed))
        self.scenes.append({"scene": world_model.scene_id, "candidates": world_model.candidates,
                            "segmentation": seg.to_dict(), "errors": wrong})

    def add_position_3dof(self, world_model, ground_truth) -> None:
        """Score ``pd:3dof`` on a world model that ran it alone (complete mode reports the 6-DOF position)."""
        matches = match_objects(world_model, ground_truth)
        truth = {t.id: t for t in ground_truth.objects if t.visible_pixels >= MIN_VISIBLE}
        for obj in world_model.objects:
            t = truth.get(matches.get(obj.id, ""))
            if t is None or not obj.has("position"):
                continue
            err = float(np.linalg.norm(np.asarray(obj.get("position"))[:2] - np.asarray(t.position)[:2]))
            self.metrics["pd:3dof position error m"].append(err)
            self.correct["pd:3dof"].append(err <= POSITION_TOL)

    def table(self) -> dict:
        """``{"symbols": {name: {...}}, "families": {family: accuracy}, "segmentation": {...}}``."""
        symbols: dict[str, dict] = {}
        families: dict[str, dict] = {}
        for prop, (prefix, values) in DISCRETE.items():
            cases = self.cases.get(prop, [])
            if not cases:
                continue
            pred = np.array([c[0] for c in cases])
            true = np.array([c[1] for c in cases])
            families[prefix] = {"accuracy": float((pred == true).mean()), "n": len(cases)}
            for v in values:
                tp = int(((pred == v) & (true == v)).sum())
                fp = int(((pred == v) & (true != v)).sum())
                fn = int(((pred != v) & (true == v)).sum())
                symbols[f"{prefix}:{v}"] = {
                    "precision": tp / (tp + fp) if tp + fp else None, "recall": tp / (tp + fn) if tp + fn else None,
                    "support": int((true == v).sum()), "predicted": int((pred == v).sum())}
        for prefix in ("bd", "pd"):
            flags = [f for k, v in self.correct.items() if k.startswith(prefix) for f in v]
            if flags:
                families[prefix] = {"accuracy": float(np.mean(flags)), "n": len(flags)}
        for k, v in self.correct.items():
            symbols[k] = {"accuracy": float(np.mean(v)), "n": len(v)}
        metrics = {k: {"mean": float(np.mean(v)), "median": float(np.median(v))} for k, v in self.metrics.items() if v}
        return {"symbols": symbols, "families": families, "metrics": metrics,
                "segmentation": self.segmentation.to_dict(), "pose": self.pose.summary()}


def evaluate(scene_ids: list[str] | None = None, pipeline=None, configuration="complete") -> dict:
    """Perceive each scene (complete mode, and ``pd:3dof`` alone) and score it; the corpus scenes by default.

    `configuration` replaces complete mode, e.g. every independent symbol but the labels (no label model)."""
    from lpmtool import world
    from lpmtool.perception import Pipeline

    pipeline = pipeline or Pipeline()
    ids = scene_ids or world.list_scenes()
    scores = PerceptionScores()
    for sid in ids:
        obs, gt = world.get_observation(sid), world.get_ground_truth(sid)
        scores.add_scene(pipeline.perceive(obs, configuration), gt, obs.camera)
        scores.add_position_3dof(pipeline.perceive(obs, ["pd:3dof"]), gt)
    out = scores.table()
    out["scenes"] = scores.scenes
    return out
