"""Symmetry-aware 6-DOF pose errors of perceived objects against the simulator's ground truth.

For each perceived object with an ``orientation`` matched to a true object:

- ``translation_mm``: distance between the perceived position and the true body centre (3-D);
- ``rotation_deg``: the geodesic angle between the perceived and the true rotation, minimised over the true
  kind's symmetries (`lpmtool.perception.shape_models`: a box's four half-turns, a can's flip); for bodies of
  revolution, cups and gears only the axis is compared (rotation about it is not observable); balls have no
  rotation error (they count in translation only);
- ``add_s_mm``: ADD-S, the mean distance between corresponding points of the true kind's model at the perceived
  and at the true pose, minimised over the kind's symmetries (symmetric objects are not penalised for an
  equivalent pose; see `add_s_mm` for why not nearest neighbours of a sample);

- ``mssd_mm``: BOP's Maximum Symmetry-aware Surface Distance, the largest distance between a model point at the
  perceived pose and the same point at the true pose, minimised over the kind's symmetries (`symmetries`: the
  discrete ones of the model library, and for cups, cans and gears every turn about the axis in
  `AXIAL_STEP_DEG` steps; a ball's rotation is free, so only its centre counts);
- ``mspd_px`` (when the camera is known): BOP's Maximum Symmetry-aware Projection Distance, the same in pixels
  of the image;
- ``bop``: the average recall (AR) of BOP 2019–2023 over MSSD and MSPD: the share of objects whose error is
  below each threshold (MSSD: 5 %..50 % of the object's diameter, MSPD: 5..50 px at a 640-px-wide image), averaged
  over the thresholds, then over the two measures (VSD is not rendered here). ``ar`` is over the posed
  objects; ``ar_visible`` counts every visible true object that got no pose (missed, merged) as a failure, as
  BOP does.

Summaries give ``median``, ``p90`` and ``n``, overall and per label (the true YCB label, or the kind for gears,
blocks, balls and cups).
"""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np

from lpmtool.perception.shape_models import library
from lpmtool.rotations import quaternion_matrix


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


#: Step of the discretised continuous symmetry of bodies of revolution (cups, cans, gears) for MSSD and MSPD: at
#: 2.5° a 10-cm-wide object's points lie within 1.1 mm of the nearest symmetric copy (BOP asks 1 % of the diameter).
AXIAL_STEP_DEG = 2.5
#: BOP thresholds: MSSD as fractions of the object's diameter, MSPD in pixels at an image 640 pixels wide.
MSSD_THRESHOLDS = tuple(round(0.05 * k, 2) for k in range(1, 11))
MSPD_THRESHOLDS = tuple(5.0 * k for k in range(1, 11))
_EVAL_STRIDE = 3  # every 3rd model point (500 of 1,500) for the maximum distances


def _rz_deg(deg: float) -> np.ndarray:
    c, s_ = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])


_SYMMETRIES: dict[str, np.ndarray] = {}


def symmetries(kind: str) -> np.ndarray:
    """(S, 3, 3) rotations of the `kind` model's frame that map its surface onto itself (the identity first):
    the model library's discrete ones, and for an axial model every turn about z in `AXIAL_STEP_DEG` steps
    composed with them."""
    hit = _SYMMETRIES.get(kind)
    if hit is None:
        model = library()[kind]
        out = list(model.symmetries)
        if model.axial:
            turns = [_rz_deg(AXIAL_STEP_DEG * k) for k in range(int(round(360 / AXIAL_STEP_DEG)))]
            out = [t @ s for s in model.symmetries for t in turns]
        hit = _SYMMETRIES[kind] = np.stack(out)
    return hit


_DIAMETERS: dict[str, float] = {}


def diameter_m(kind: str) -> float:
    """The largest distance between two points of the `kind` model at scale 1 (BOP's object diameter)."""
    hit = _DIAMETERS.get(kind)
    if hit is None:
        from scipy.spatial import ConvexHull

        pts = library()[kind].points
        hull = pts[ConvexHull(pts).vertices]
        diff = hull[:, None, :] - hull[None, :, :]
        hit = _DIAMETERS[kind] = float(np.sqrt(np.einsum("ijk,ijk->ij", diff, diff).max()))
    return hit


def _true_scale(true_object) -> float:
    model = library()[true_object.kind]
    return float(np.median(np.asarray(true_object.extent) / model.extent))


def _placements(perceived_position, perceived_q, true_object) -> tuple[np.ndarray, np.ndarray]:
    """The true model's points at the perceived pose (P, 3) and at the true pose composed with each of its
    symmetries (S, P, 3); a ball's perceived rotation is replaced by the true one (it has no observable rotation)."""
    model = library()[true_object.kind]
    pts = model.points[::_EVAL_STRIDE] * _true_scale(true_object)
    rt = quaternion_matrix(true_object.orientation)
    rp = rt if model.spherical else quaternion_matrix(perceived_q)
    at_est = pts @ rp.T + np.asarray(perceived_position, float)
    syms = np.eye(3)[None] if model.spherical else symmetries(true_object.kind)
    at_true = np.einsum("pj,sij,ki->spk", pts, syms, rt) + np.asarray(true_object.position, float)
    return at_est, at_true


def mssd_mm(perceived_position, perceived_q, true_object) -> float:
    """BOP's MSSD in mm: min over the symmetries of the largest point distance."""
    at_est, at_true = _placements(perceived_position, perceived_q, true_object)
    d = np.sqrt(((at_true - at_est[None]) ** 2).sum(axis=2))
    return float(d.max(axis=1).min() * 1000)


def add_s_mm(perceived_position, perceived_q, true_object) -> float:
    """ADD-S in mm: the mean distance between corresponding points of the true kind's model (at the true scale)
    at the perceived and at the true pose, minimised over the kind's `symmetries` (a ball: its centre's distance).

    Until 2026-12-25 this was the mean nearest-neighbour distance between two 500-point samples, which counts the
    samples' spacing (several mm on a box's faces) as error whenever the pose is a symmetric copy of the truth:
    on the clutter piles its median was 5.1 mm for a median MSSD of 0.9 mm. With the symmetries explicit the
    distance is that of the model's surface, which is what ADD-S means."""
    at_est, at_true = _placements(perceived_position, perceived_q, true_object)
    d = np.sqrt(((at_true - at_est[None]) ** 2).sum(axis=2))
    return float(d.mean(axis=1).min() * 1000)


def _project(points: np.ndarray, camera) -> np.ndarray:
    h = np.concatenate([points, np.ones((*points.shape[:-1], 1))], axis=-1) @ np.asarray(camera.extrinsics).T
    uvw = h[..., :3] @ np.asarray(camera.intrinsics).T
    return uvw[..., :2] / uvw[..., 2:3]


def mspd_px(perceived_position, perceived_q, true_object, camera) -> float:
    """BOP's MSPD in pixels: min over the symmetries of the largest distance between projected points."""
    at_est, at_true = _placements(perceived_position, perceived_q, true_object)
    d = np.sqrt(((_project(at_true, camera) - _project(at_est, camera)[None]) ** 2).sum(axis=2))
    return float(d.max(axis=1).min())


def average_recall(rows: list[dict], extra_misses: int = 0) -> dict:
    """BOP's AR over MSSD and MSPD of scored `rows` (each with ``mssd_rel`` and, when a camera was known,
    ``mspd_px``), counting `extra_misses` objects without a pose as failures."""
    n = len(rows) + extra_misses
    if not rows:
        return {"ar_mssd": None, "ar_mspd": None, "ar": None, "n": n}
    mssd = np.array([r["mssd_rel"] for r in rows])
    ar_mssd = float(np.mean([(mssd < t).sum() / n for t in MSSD_THRESHOLDS]))
    mspd = [r["mspd_px"] for r in rows if r.get("mspd_px") is not None]
    ar_mspd = None
    if len(mspd) == len(rows):
        width_scale = rows[0].get("image_width", 640) / 640
        ar_mspd = float(np.mean([(np.asarray(mspd) < t * width_scale).sum() / n for t in MSPD_THRESHOLDS]))
    ar = None if ar_mspd is None else (ar_mssd + ar_mspd) / 2
    return {"ar_mssd": round(ar_mssd, 4), "ar_mspd": None if ar_mspd is None else round(ar_mspd, 4),
            "ar": None if ar is None else round(ar, 4), "n": n}


def _summary(values: list[float]) -> dict:
    if not values:
        return {"median": None, "p90": None, "n": 0}
    v = np.asarray(values, float)
    return {"median": round(float(np.median(v)), 3), "p90": round(float(np.percentile(v, 90)), 3), "n": len(v)}


class PoseErrors:
    """Collects per-object pose errors; `summary()` is the ``pose`` section of ``perception eval --json``."""

    def __init__(self) -> None:
        self.rows: list[dict] = []
        self.unposed = 0  # visible true objects that no posed object was matched to (`miss`)

    def add(self, obj, true_object, camera=None) -> None:
        """Score one perceived object (with ``position`` and ``orientation``) against its true object; with the
        observation's `camera`, MSPD too."""
        q, pos = obj.get("orientation"), obj.get("position")
        if q is None or pos is None:
            return
        t = true_object
        mssd = mssd_mm(pos, q, t)
        self.rows.append({
            "label": t.label or t.kind, "model": obj.get("pose_model"),
            "translation_mm": float(np.linalg.norm(np.asarray(pos, float) - np.asarray(t.position)) * 1000),
            "rotation_deg": rotation_error_deg(q, t.orientation, t.kind),
            "add_s_mm": add_s_mm(pos, q, t), "mssd_mm": mssd,
            "mssd_rel": mssd / 1000 / (diameter_m(t.kind) * _true_scale(t)),
            "mspd_px": None if camera is None else mspd_px(pos, q, t, camera),
            "image_width": None if camera is None else int(camera.width)})

    def miss(self, count: int = 1) -> None:
        """Visible true objects that got no pose (not found, or merged into another's candidate)."""
        self.unposed += count

    def summary(self) -> dict:
        def block(rows: list[dict]) -> dict:
            return {k: _summary([r[k] for r in rows if r[k] is not None])
                    for k in ("translation_mm", "rotation_deg", "add_s_mm", "mssd_mm", "mspd_px")}

        by_label: dict[str, list[dict]] = defaultdict(list)
        for r in self.rows:
            by_label[r["label"]].append(r)
        wrong_model = sum(1 for r in self.rows if r["model"] is not None and r["model"] != r["label"])
        bop = average_recall(self.rows)
        bop_visible = average_recall(self.rows, self.unposed)
        bop = {**bop, "ar_visible": bop_visible["ar"], "n_visible": bop_visible["n"]}
        return {**block(self.rows), "bop": bop, "per_label": {k: block(v) for k, v in sorted(by_label.items())},
                "other_model_registered": wrong_model}
