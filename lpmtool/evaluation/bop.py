"""BOP's pose-error functions MSSD and MSPD and their average recall (Hodaň et al., BOP Challenge 2019–2023).

For an estimated pose (R_e, t_e) and the true pose (R_g, t_g) of a model with vertices X and symmetries S:

- MSSD = min_S max_x ‖(R_e x + t_e) − (R_g S x + t_g)‖ (maximum symmetry-aware surface distance, metres);
- MSPD = min_S max_x ‖π(R_e x + t_e) − π(R_g S x + t_g)‖ (the same in the image, pixels; π the camera).

A pose is correct at threshold θ when the error is below it. BOP's thresholds: MSSD θ ∈ {0.05, 0.10, …, 0.50}
× the object's diameter; MSPD θ ∈ {5, 10, …, 50} px × w / 640 (w the image width). The recall at a threshold is the
fraction of the true objects (here the visible ones, `matching.MIN_VISIBLE` pixels; BOP keeps those ≥ 10 %
visible) with a correct estimate: an object nobody estimated counts as wrong. AR_MSSD and AR_MSPD are the mean
recalls over their thresholds; the reported AR is their mean (VSD, which needs rendered depth of every
estimate, is left out).

Symmetries: the model library's discrete ones (`shape_models.ShapeModel.symmetries`), and for bodies of revolution
(``axial``: cans, cups, gears — gear teeth ignored as in the library) the continuous rotation about the model
axis, discretised in `AXIAL_STEP_DEG` steps; a ball's error is its centre's (any rotation maps it onto itself).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lpmtool.evaluation.pose import quaternion_matrix
from lpmtool.perception.shape_models import library

MSSD_THRESHOLDS = tuple(round(0.05 * k, 2) for k in range(1, 11))  # × diameter
MSPD_THRESHOLDS_PX = tuple(5 * k for k in range(1, 11))  # × image width / 640
AXIAL_STEP_DEG = 5
_VERTEX_STRIDE = 4  # every 4th model point (the library holds ~2,000 a model)


def _rz(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def symmetries(kind: str) -> np.ndarray:
    """(S, 3, 3): the kind's symmetry rotations, the continuous ones discretised (identity first)."""
    model = library()[kind]
    discrete = np.asarray(model.symmetries, float)
    if not model.axial:
        return discrete
    turns = [_rz(math.radians(a)) for a in range(0, 360, AXIAL_STEP_DEG)]
    return np.array([t @ s for s in discrete for t in turns])


def _model_points(kind: str, extent) -> tuple[np.ndarray, float]:
    """The kind's vertices at the instance's scale and its diameter (metres)."""
    from scipy.spatial.distance import pdist

    model = library()[kind]
    scale = float(np.median(np.asarray(extent, float) / model.extent))
    pts = model.points[::_VERTEX_STRIDE] * scale
    return pts, float(pdist(pts).max())


def _project(points: np.ndarray, camera) -> np.ndarray:
    cam = points @ camera.extrinsics[:3, :3].T + camera.extrinsics[:3, 3]
    uvw = cam @ camera.intrinsics.T
    return uvw[:, :2] / uvw[:, 2:3]


def pose_errors(position, quaternion, true_object, camera) -> tuple[float, float, float]:
    """(MSSD m, MSPD px, diameter m) of an estimated pose against `true_object` (a `TrueObject`)."""
    pts, diameter = _model_points(true_object.kind, true_object.extent)
    t_e = np.asarray(position, float)
    t_g = np.asarray(true_object.position, float)
    if library()[true_object.kind].spherical:
        centres = _project(np.array([t_e, t_g]), camera)
        return float(np.linalg.norm(t_e - t_g)), float(np.linalg.norm(centres[0] - centres[1])), diameter
    est = pts @ quaternion_matrix(quaternion).T + t_e
    est_px = _project(est, camera)
    r_g = quaternion_matrix(true_object.orientation)
    mssd = mspd = math.inf
    for s in symmetries(true_object.kind):
        gt = pts @ (r_g @ s).T + t_g
        mssd = min(mssd, float(np.linalg.norm(est - gt, axis=1).max()))
        mspd = min(mspd, float(np.linalg.norm(est_px - _project(gt, camera), axis=1).max()))
    return mssd, mspd, diameter


@dataclass
class BopRecall:
    """Collects (MSSD / diameter, MSPD px) per true object; None for an object with no estimate."""

    image_width: int = 640
    rows: list[tuple[float, float] | None] = field(default_factory=list)

    def add(self, position, quaternion, true_object, camera) -> None:
        if position is None or quaternion is None:
            self.rows.append(None)
            return
        mssd, mspd, diameter = pose_errors(position, quaternion, true_object, camera)
        self.image_width = camera.width
        self.rows.append((mssd / diameter, mspd))

    def add_missing(self) -> None:
        self.rows.append(None)

    def __iadd__(self, other: BopRecall) -> BopRecall:
        self.rows.extend(other.rows)
        self.image_width = other.image_width
        return self

    def summary(self) -> dict:
        n = len(self.rows)
        if not n:
            return {"ar": None, "ar_mssd": None, "ar_mspd": None, "n": 0, "estimated": 0}
        rel = np.array([r[0] if r else np.inf for r in self.rows])
        px = np.array([r[1] if r else np.inf for r in self.rows])
        ar_mssd = float(np.mean([(rel < th).mean() for th in MSSD_THRESHOLDS]))
        ar_mspd = float(np.mean([(px < th * self.image_width / 640).mean() for th in MSPD_THRESHOLDS_PX]))
        return {"ar": round((ar_mssd + ar_mspd) / 2, 4), "ar_mssd": round(ar_mssd, 4),
                "ar_mspd": round(ar_mspd, 4), "n": n, "estimated": sum(r is not None for r in self.rows)}
