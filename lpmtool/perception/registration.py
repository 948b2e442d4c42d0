"""Model-based 6-DOF pose: register a catalogue model (`shape_models`) to one candidate's points.

Point-to-plane ICP (NumPy + a SciPy k-d tree on the model; Open3D's ICP measured 25–47 ms per object here,
this one a few ms on the same points), seeded by the candidate's upright oriented box:

1. seeds: the box's yaw times each of the 24 axis rotations, one per class of the model's symmetries (a
   crackers box has 6 distinct seeds, a can 3: standing, lying along either footprint axis, a ball 1); each seed
   is scored by how well the rotated model's extent explains the box's extent (for kinds that come in several
   sizes, after the best common scale), and the best `SEEDS` seeds of all the model kinds asked for are kept;
   a seed's centre is the box's footprint centre at the points' top minus half the seed's height (so an
   object resting on another one starts at the right height);
2. each seed runs `COARSE_ITERATIONS` steps of robust (Tukey-weighted) point-to-plane ICP on a strided
   subsample of the points; scaled kinds (gears, blocks, balls, cups) also fit their scale, clamped to the
   catalogue's range;
3. the seed with the lowest robust residual is refined on more points.

The scene points are matched to the model (every visible point has a model point, while most of the model is
out of view), which is what a one-sided view of an object needs. Global registration (FPFH + RANSAC) is not
used: with the box seeds ICP converges on the corpus and clutter scenes (docs/PERCEPTION.md has the figures),
and FPFH + RANSAC measured 170–240 ms per object here, several times the whole per-object budget.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lpmtool.perception.bbox import OrientedBox
from lpmtool.perception.shape_models import ShapeModel, axis_rotations, library

SEEDS = 3
COARSE_POINTS, FINE_POINTS = 60, 150
COARSE_ITERATIONS, FINE_ITERATIONS = 6, 8
ROBUST_START, ROBUST_END = 0.012, 0.004  # m: Tukey threshold, shrinking over the iterations
PLANE_REACH = 0.008  # m: beyond this from the nearest model point, a point's error is that distance
QUERY_EPS = 0.5  # approximate nearest neighbours (within 1.5x the true distance): about twice as fast
CONVERGED = 5e-5  # m / rad: an update smaller than this stops the iterations
TOP_BAND, MISSING_DISTANCE = 0.01, 0.006  # m: the band under the top that must be seen; "seen" distance
MISSING_WEIGHT = 0.004  # m of residual per unit share of missing top surface
REFIT_RESIDUAL = 0.002  # m: a final residual above this tries the fallback kinds too
PCA_SEED_PENALTY = 0.05  # seeds from the principal axes rank after equally good upright-box seeds
MISSING_STRIDE = 3  # every 3rd model point is enough to see missing top surface
SCENE_TREE_POINTS = 1500  # at most about this many points answer "is this model point seen?"
GOOD_ENOUGH = 0.001  # m: a coarse residual below this (sensor noise level) is not worth trying other seeds


@dataclass(frozen=True)
class Registration:
    """A model placed in the table frame: point ``m`` of the model is at ``scale * rotation @ m + translation``."""

    kind: str
    rotation: np.ndarray
    translation: np.ndarray
    scale: float
    residual: float  # m: robust mean point-to-plane distance of the points to the placed model

    @property
    def quaternion(self) -> np.ndarray:
        return rotation_to_quaternion(self.rotation)


def rotation_to_quaternion(r: np.ndarray) -> np.ndarray:
    """(x, y, z, w) of a rotation matrix, w >= 0."""
    m = np.asarray(r, float)
    tr = np.trace(m)
    if tr > 0:
        s = 2 * np.sqrt(tr + 1)
        q = np.array([(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4])
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2 * np.sqrt(1 + m[i, i] - m[j, j] - m[k, k])
        q = np.zeros(4)
        q[i] = s / 4
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
        q[3] = (m[k, j] - m[j, k]) / s
    q /= np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def _rz(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rodrigues(w: np.ndarray) -> np.ndarray:
    theta = float(np.linalg.norm(w))
    if theta < 1e-12:
        return np.eye(3)
    k = w / theta
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(theta) * kx + (1 - np.cos(theta)) * kx @ kx


def seed_rotations(model: ShapeModel) -> list[np.ndarray]:
    """One axis rotation per class of the model's symmetries (model frame -> box frame)."""
    reps = _SEED_ROTATIONS.get(model.kind)
    if reps is not None:
        return reps
    reps = _SEED_ROTATIONS[model.kind] = []
    for r in axis_rotations():
        if not any(np.allclose(r, rep @ s) for rep in reps for s in model.symmetries):
            reps.append(r)
    return reps


_TREES: dict[str, object] = {}
_SEED_ROTATIONS: dict[str, list[np.ndarray]] = {}  # kind -> k-d tree of its model points, built once per process


def _tree(model: ShapeModel):  # noqa: ANN202 - scipy cKDTree
    tree = _TREES.get(model.kind)
    if tree is None:
        from scipy.spatial import cKDTree

        tree = _TREES[model.kind] = cKDTree(model.points)
    return tree


def warm_up() -> None:
    """Load the model library and build every model's k-d tree (once per process)."""
    for model in library().values():
        _tree(model)
        seed_rotations(model)


def _seed_score(model: ShapeModel, rot: np.ndarray, box_extent: np.ndarray) -> tuple[float, float]:
    """(mismatch, scale): mean |log| ratio of the box's extent to the seed's, after the best allowed scale."""
    seen = np.abs(rot) @ model.extent
    ratio = np.log(np.maximum(box_extent, 1e-3) / seen)
    lo, hi = model.scale_range
    scale = float(np.clip(np.exp(np.median(ratio)), lo, hi)) if model.scalable else 1.0
    return float(np.mean(np.abs(ratio - np.log(scale)))), scale


def _subsample(points: np.ndarray, n: int) -> np.ndarray:
    step = max(1, len(points) // n)
    return points[::step]


def _icp(model: ShapeModel, points: np.ndarray, rotation: np.ndarray, translation: np.ndarray, scale: float,
         iterations: int) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Robust point-to-plane ICP in the model frame; returns (rotation, translation, scale, residual)."""
    tree = _tree(model)
    # scene -> model: q = a * R @ p + b  (a = 1 / scale)
    rs = rotation.T.copy()
    a = 1.0 / scale
    b = -a * (rs @ translation)
    lo, hi = model.scale_range
    residual = np.inf
    pts_model, nrm_model = model.points, model.normals
    ncol = 7 if model.scalable else 6
    for it in range(iterations):
        tau = ROBUST_START + (ROBUST_END - ROBUST_START) * it / max(1, iterations - 1)
        q = points @ (a * rs).T + b
        dist, idx = tree.query(q, eps=QUERY_EPS)
        n = nrm_model[idx]
        r = ((q - pts_model[idx]) * n).sum(axis=1)
        # The steps weigh points by their point-to-plane distance (Tukey; it lets a far seed slide into place),
        # but the residual that ranks seeds counts a point far from every model point by that distance
        # (otherwise an upside-down cup's rim plane "explains" the inner floor). Scene metres throughout.
        abs_r = np.abs(r)
        u = abs_r / (a * tau)
        w = np.where(u < 1, (1 - u * u) ** 2, 0.0)
        err = np.where(dist < PLANE_REACH * a, abs_r, dist) / a
        residual = float(np.minimum(err, tau).mean())
        wsum = float(w.sum())
        if wsum < 6:
            break
        jac = np.empty((len(q), ncol))
        jac[:, 0] = q[:, 1] * n[:, 2] - q[:, 2] * n[:, 1]
        jac[:, 1] = q[:, 2] * n[:, 0] - q[:, 0] * n[:, 2]
        jac[:, 2] = q[:, 0] * n[:, 1] - q[:, 1] * n[:, 0]
        jac[:, 3:6] = n
        if model.scalable:
            jac[:, 6] = (q * n).sum(axis=1)
        jw = jac * w[:, None]
        h = jac.T @ jw
        # Damping: the scale is not observable on its own from a one-sided view (a cube's visible faces move
        # together with the scale and a translation along their diagonal), so each step changes it only as much
        # as the data insist; the pose parameters get a negligible ridge.
        h[np.diag_indices(ncol)] += 1e-6 * wsum
        if model.scalable:
            h[6, 6] *= 2.0
        x = np.linalg.solve(h, -(jw.T @ r))
        r_inc = _rodrigues(x[:3])
        grow = 1.0 + (float(np.clip(x[6], -0.05, 0.05)) if model.scalable else 0.0)
        new_a = float(np.clip(a * grow, 1 / hi, 1 / lo))
        grow, a = new_a / a, new_a
        rs = r_inc @ rs
        b = grow * (r_inc @ b) + x[3:6]
        if float(x[:6] @ x[:6]) < CONVERGED * CONVERGED:
            break
    u_, _, vt = np.linalg.svd(rs)  # keep it a rotation
    rs = u_ @ vt
    rotation = rs.T
    return rotation, -(rotation @ b) / a, 1.0 / a, residual


def _missing_top(model: ShapeModel, rotation: np.ndarray, translation: np.ndarray, scale: float, scene_tree,
                 top: float) -> float:
    """Share of the placed model's upward faces near the points' top that no point shows. Point-to-scene
    residuals cannot see missing surface: an upside-down cup explains a cup's visible points as well as an
    upright one, but its closed bottom would face the camera where the scene shows the opening."""
    placed = scale * (model.points[::MISSING_STRIDE] @ rotation.T) + translation
    up = (model.normals[::MISSING_STRIDE] @ rotation.T)[:, 2]
    sel = (np.abs(up) > 0.8) & (placed[:, 2] > top - TOP_BAND)
    if sel.sum() < 5:
        return 0.0
    dist, _ = scene_tree.query(placed[sel], distance_upper_bound=MISSING_DISTANCE)
    return float(np.mean(~np.isfinite(dist)))


def _pca_frame(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rotation with the points' principal axes as columns, right-handed; extents along them; box centre)."""
    sample = points[:: max(1, len(points) // 600)]
    mean = sample.mean(axis=0)
    _, vecs = np.linalg.eigh(np.cov((sample - mean).T))
    frame = vecs[:, ::-1].copy()  # major axis first
    if np.linalg.det(frame) < 0:
        frame[:, 2] = -frame[:, 2]
    local = points @ frame
    lo, hi = local.min(axis=0), local.max(axis=0)
    return frame, hi - lo, frame @ (0.5 * (lo + hi))


def register(points: np.ndarray, box: OrientedBox, kinds: Sequence[str],
             models: dict[str, ShapeModel] | None = None, fallback: Sequence[str] = ()) -> Registration:
    """The best registration of any of `kinds` to `points` (table frame), seeded by `box`.

    When the best fit is still poor (residual above `REFIT_RESIDUAL`: a wrong label, or an object lying in
    a way the box does not show) the `fallback` kinds are tried too and the lowest residual wins.
    """
    from scipy.spatial import cKDTree

    models = models or library()
    points = np.asarray(points, float)
    top = float(points[:, 2].max())
    scene_tree = cKDTree(points[:: max(1, len(points) // SCENE_TREE_POINTS)])
    pca_rot, pca_extent, pca_centre = _pca_frame(points)
    # seed frames: the upright box (objects standing or lying flat) and the points' principal axes (leaning)
    frames = [(_rz(box.yaw), box.extent, None), (pca_rot, pca_extent, pca_centre)]
    coarse = _subsample(points, COARSE_POINTS)
    fine = _subsample(points, FINE_POINTS)

    def fit(kind_list: Sequence[str]) -> tuple[float, str, np.ndarray, np.ndarray, float]:
        seeds = []
        for kind in kind_list:
            model = models[kind]
            for rot in seed_rotations(model):
                for f, (frame, extent, centre) in enumerate(frames):
                    mismatch, scale = _seed_score(model, rot, extent)
                    seeds.append((mismatch + PCA_SEED_PENALTY * f, kind, frame @ rot, scale, centre, rot))
        seeds.sort(key=lambda s: s[0])
        best = None
        for _, kind, rotation, scale, centre, rot in seeds[:SEEDS]:
            model = models[kind]
            if centre is None:  # upright box: its footprint centre, the top at the points' top
                height = float((np.abs(rot) @ model.extent)[2]) * scale
                centre = np.array([box.center[0], box.center[1], top - height / 2])
            r, t, s, res = _icp(model, coarse, rotation, centre, scale, COARSE_ITERATIONS)
            res += MISSING_WEIGHT * _missing_top(model, r, t, s, scene_tree, top)
            if best is None or res < best[0]:
                best = (res, kind, r, t, s)
            if res < GOOD_ENOUGH:  # the seeds come best-explained first: a fit this close ends the search
                break
        assert best is not None, "register() needs at least one model kind"
        _, kind, r, t, s = best
        r, t, s, res = _icp(models[kind], fine, r, t, s, FINE_ITERATIONS)
        return res + MISSING_WEIGHT * _missing_top(models[kind], r, t, s, scene_tree, top), kind, r, t, s

    best = fit(kinds)
    others = [k for k in fallback if k not in kinds]
    if best[0] > REFIT_RESIDUAL and others:
        best = min(best, fit(others), key=lambda b: b[0])
    res, kind, r, t, s = best
    return Registration(kind=kind, rotation=r, translation=t, scale=s, residual=res)
