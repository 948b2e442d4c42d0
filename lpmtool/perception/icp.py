"""The batched ICP engine of `registration`: robust (Tukey-weighted) point-to-plane ICP in the model frame,
NumPy + a SciPy k-d tree per catalogue model, many jobs (model, points, starting pose) in lockstep
(`_icp_batch`), each job's result independent of the batch."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lpmtool.perception.shape_models import ShapeModel

ROBUST_START, ROBUST_END = 0.012, 0.004  # m: Tukey threshold, shrinking over the iterations
PLANE_REACH = 0.008  # m: beyond this from the nearest model point, a point's error is that distance
QUERY_EPS = 0.5  # approximate nearest neighbours (within 1.5x the true distance): about twice as fast
CONVERGED = 5e-5  # m / rad: an update smaller than this stops the iterations


def _rodrigues(w: np.ndarray) -> np.ndarray:
    theta = float(np.linalg.norm(w))
    if theta < 1e-12:
        return np.eye(3)
    k = w / theta
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(theta) * kx + (1 - np.cos(theta)) * kx @ kx


_TREES: dict[str, object] = {}  # kind -> k-d tree of its model points, built once per process


def _tree(model: ShapeModel):  # noqa: ANN202 - scipy cKDTree
    tree = _TREES.get(model.kind)
    if tree is None:
        from scipy.spatial import cKDTree

        tree = _TREES[model.kind] = cKDTree(model.points)
    return tree


def _catalogue_arrays(models: dict[str, ShapeModel]) -> tuple[np.ndarray, np.ndarray, dict[str, int]]:
    """Every model's points and normals in one array each, and each kind's offset into them (k-d tree indices of
    a kind + its offset index the concatenation), built once per model library."""
    key = id(models)
    hit = _CATALOGUE.get(key)
    if hit is None or hit[0] is not models:
        kinds = list(models)
        offsets, at = {}, 0
        for k in kinds:
            offsets[k] = at
            at += len(models[k].points)
        hit = _CATALOGUE[key] = (models, np.concatenate([models[k].points for k in kinds]),
                                 np.concatenate([models[k].normals for k in kinds]), offsets)
    return hit[1], hit[2], hit[3]


_CATALOGUE: dict[int, tuple] = {}


def _rodrigues_batch(w: np.ndarray) -> np.ndarray:
    """`_rodrigues` of each row of `w` (B, 3): cos θ I + sin θ [k]ₓ + (1 - cos θ) k kᵀ, elementwise."""
    theta = np.sqrt(np.einsum("ij,ij->i", w, w))
    small = theta < 1e-12
    k = w / np.where(small, 1.0, theta)[:, None]
    c = np.cos(theta)
    skew = ((np.sin(theta)[:, None] * k)[:, _SKEW_FROM] * _SKEW_SIGN).reshape(-1, 3, 3)
    out = (1 - c)[:, None, None] * (k[:, :, None] * k[:, None, :]) + skew + c[:, None, None] * _EYE3
    if small.any():
        out[small] = _EYE3
    return out


#: [k]ₓ row by row, from the components of k: (0, -k2, k1; k2, 0, -k0; -k1, k0, 0)
_SKEW_FROM = np.array([0, 2, 1, 2, 0, 0, 1, 0, 0])
_SKEW_SIGN = np.array([0.0, -1.0, 1.0, 1.0, 0.0, -1.0, -1.0, 1.0, 0.0])
_EYE3 = np.eye(3)


def _matmul3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(B, 3, 3) @ (B, 3, k) as elementwise products summed in a fixed order: each item's result depends on that
    item only, whatever the batch (a BLAS call may block a stack differently)."""
    return a[:, :, 0, None] * b[:, None, 0] + a[:, :, 1, None] * b[:, None, 1] + a[:, :, 2, None] * b[:, None, 2]


@dataclass
class _Job:
    """One ICP run: a model, scene points (table frame) and the starting pose."""

    model: ShapeModel
    points: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    scale: float


@dataclass
class _Packed:
    """The points of the ICP jobs still running, packed for one vectorised step (see `_icp_batch`)."""

    live: np.ndarray  # indices of the running jobs
    pts: np.ndarray  # (N, 4) their points, homogeneous: q = [aR | b] @ p
    seg: np.ndarray  # (N,) each point's position in `live`
    counts: np.ndarray  # (L,) each running job's number of points
    starts: np.ndarray  # (L,) first row of each running job
    spans: list[tuple[int, int]]  # each running job's rows
    groups: list[tuple[str, np.ndarray]]  # the rows of each model kind
    scal_pt: np.ndarray  # (N,) whether the point's model fits its scale
    eye_live: np.ndarray  # (L, 7, 7)
    cols: np.ndarray  # (N, 8) per point: the Jacobian's 7 columns and the residual


def _pack(jobs: Sequence[_Job], active: np.ndarray, counts: np.ndarray, kind_ids: np.ndarray,
          kind_names: list[str], scalable: np.ndarray) -> _Packed | None:
    """Pack the points of the jobs still running (None when none is)."""
    live = np.flatnonzero(active)
    if not live.size:
        return None
    pts = np.concatenate([jobs[i].points for i in live])
    pts = np.concatenate([pts, np.ones((len(pts), 1))], axis=1)
    seg = np.repeat(np.arange(len(live)), counts[live])
    ends = np.cumsum(counts[live])
    starts = ends - counts[live]
    spans = list(zip(starts.tolist(), ends.tolist(), strict=True))
    kind_pt = kind_ids[live][seg]
    order = np.argsort(kind_pt, kind="stable")
    bounds = np.searchsorted(kind_pt[order], np.arange(len(kind_names) + 1))
    groups = [(kind_names[k], order[bounds[k]:bounds[k + 1]]) for k in range(len(kind_names))
              if bounds[k + 1] > bounds[k]]
    return _Packed(live, pts, seg, counts[live], starts, spans, groups, scalable[live][seg],
                   np.broadcast_to(np.eye(7), (len(live), 7, 7)), np.empty((len(pts), 8)))


def _icp_rows(packed: _Packed, affine: np.ndarray, a_live: np.ndarray, tau: float,
              models: dict[str, ShapeModel], catalogue: tuple[np.ndarray, np.ndarray, dict[str, int]]
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One ICP step's correspondences for the running jobs: per job its residual, its inlier weight and its
    normal matrix Jᵀ W J in [:7, :7] with the gradient Jᵀ W r in [:7, 7]."""
    cat_points, cat_normals, offsets = catalogue
    seg, cols = packed.seg, packed.cols
    q = np.einsum("nj,nij->ni", packed.pts, affine[seg])
    dist = np.empty(len(q))
    idx = np.empty(len(q), dtype=np.int64)
    for kind, rows in packed.groups:
        d, ix = _tree(models[kind]).query(q[rows], eps=QUERY_EPS)
        dist[rows], idx[rows] = d, ix + offsets[kind]
    n = cat_normals[idx]
    r = np.einsum("ni,ni->n", q - cat_points[idx], n)
    # The steps weigh points by their point-to-plane distance (Tukey; it lets a far seed slide into place),
    # but the residual that ranks seeds counts a point far from every model point by that distance
    # (otherwise an upside-down cup's rim plane "explains" the inner floor). Scene metres throughout.
    a_pt = a_live[seg]
    abs_r = np.abs(r)
    u = abs_r / (a_pt * tau)
    w = np.where(u < 1, (1 - u * u) ** 2, 0.0)
    err = np.where(dist < PLANE_REACH * a_pt, abs_r, dist) / a_pt
    residual = np.add.reduceat(np.minimum(err, tau), packed.starts) / packed.counts
    wsum = np.add.reduceat(w, packed.starts)
    cols[:, 0] = q[:, 1] * n[:, 2] - q[:, 2] * n[:, 1]
    cols[:, 1] = q[:, 2] * n[:, 0] - q[:, 0] * n[:, 2]
    cols[:, 2] = q[:, 0] * n[:, 1] - q[:, 1] * n[:, 0]
    cols[:, 3:6] = n
    cols[:, 6] = np.where(packed.scal_pt, np.einsum("ni,ni->n", q, n), 0.0)  # a rigid model's scale column is 0
    cols[:, 7] = r
    weighted = cols * w[:, None]
    # per job, one product of its own rows (the same rows, so the same sums, in any batch)
    normal = np.stack([cols[s0:s1].T @ weighted[s0:s1] for s0, s1 in packed.spans])
    return residual, wsum, normal


def _icp_batch(jobs: Sequence[_Job], iterations: int, models: dict[str, ShapeModel]
               ) -> list[tuple[np.ndarray, np.ndarray, float, float]]:
    """Robust point-to-plane ICP in the model frame for every job at once; per job (rotation, translation,
    scale, residual).

    The jobs run in lockstep, one vectorised step for all of them per iteration (the Python and NumPy overhead of
    a step, most of a small ICP's time, is paid once per batch instead of once per job); a job that has
    converged, or has too few inliers, stops updating as it would alone. Every per-job quantity is computed from
    that job's points only (elementwise arithmetic, per-job sums, per-job solves), so a job's result does not
    depend on what else is in the batch (`tests/test_perception_registration.py`).
    """
    if not jobs:
        return []
    catalogue = _catalogue_arrays(models)
    n_jobs = len(jobs)
    counts = np.array([len(j.points) for j in jobs])
    # scene -> model: q = a * R @ p + b  (a = 1 / scale)
    rs = np.stack([j.rotation.T for j in jobs])
    a = 1.0 / np.array([float(j.scale) for j in jobs])
    b = -a[:, None] * _matmul3(rs, np.stack([j.translation for j in jobs])[:, :, None])[:, :, 0]
    lo = np.array([j.model.scale_range[0] for j in jobs])
    hi = np.array([j.model.scale_range[1] for j in jobs])
    scalable = np.array([j.model.scalable for j in jobs])
    kind_names = sorted({j.model.kind for j in jobs})
    kind_ids = np.array([kind_names.index(j.model.kind) for j in jobs])
    inv_lo, inv_hi = 1 / lo, 1 / hi
    residual = np.full(n_jobs, np.inf)
    # the damped normal equations' diagonal factor: the scale step counts double (see below)
    doubling = np.ones((n_jobs, 7, 7))
    doubling[scalable, 6, 6] = 2.0
    active = np.ones(n_jobs, dtype=bool)
    packed = None
    for it in range(iterations):
        if packed is None or len(packed.live) != int(active.sum()):  # (re)pack the jobs still running
            packed = _pack(jobs, active, counts, kind_ids, kind_names, scalable)
            if packed is None:
                break
        live = packed.live
        tau = ROBUST_START + (ROBUST_END - ROBUST_START) * it / max(1, iterations - 1)
        affine = np.concatenate([a[live, None, None] * rs[live], b[live][:, :, None]], axis=2)  # (L, 3, 4)
        residual[live], wsum, normal = _icp_rows(packed, affine, a[live], tau, models, catalogue)
        step = wsum >= 6  # fewer inliers than this: the job stops where it is
        # Damping: the scale is not observable on its own from a one-sided view (a cube's visible faces move
        # together with the scale and a translation along their diagonal), so each step changes it only as much
        # as the data insist; the pose parameters get a negligible ridge.
        h = (normal[:, :7, :7] + (1e-6 * wsum)[:, None, None] * packed.eye_live) * doubling[live]
        g = normal[:, :7, 7]
        if not step.all():
            h, g = h[step], g[step]
        moving = live[step]
        if moving.size:
            x = np.linalg.solve(h, -g[:, :, None])[:, :, 0]
            r_inc = _rodrigues_batch(x[:, :3])
            grow = 1.0 + np.minimum(np.maximum(x[:, 6], -0.05), 0.05)  # (x[6] = 0 for a rigid model)
            new_a = np.minimum(np.maximum(a[moving] * grow, inv_hi[moving]), inv_lo[moving])
            grow = new_a / a[moving]
            a[moving] = new_a
            rs[moving] = _matmul3(r_inc, rs[moving])
            b[moving] = grow[:, None] * _matmul3(r_inc, b[moving][:, :, None])[:, :, 0] + x[:, 3:6]
            active[moving[np.einsum("ij,ij->i", x[:, :6], x[:, :6]) < CONVERGED * CONVERGED]] = False
        active[live[~step]] = False
    u_, _, vt = np.linalg.svd(rs)  # keep it a rotation
    rotation = np.transpose(u_ @ vt, (0, 2, 1))
    translation = -_matmul3(rotation, b[:, :, None])[:, :, 0] / a[:, None]
    return [(rotation[i], translation[i], float(1.0 / a[i]), float(residual[i])) for i in range(n_jobs)]
