"""Geometry elements ``gd:*``: RANSAC fits of a sphere, a cylinder and a cuboid to a candidate's points.

The camera sees each object from one side, so every model is fitted to a *partial* surface, and every model
uses what a settled object on a table must satisfy (points are in the table frame, z up):

- **sphere**: 4-point algebraic sphere hypotheses, least-squares refit on the inliers; it must rest on the table
  (centre height ≈ radius). Residual: ``| |p - c| - r |``.
- **cylinder**: standing (axis vertical) or lying (axis along the longer horizontal direction); the curved side
  is a circle in the plane across the axis, fitted by 3-point RANSAC + least squares (Kåsa) on the points off the
  flat caps; the caps are planes at the ends. A lying cylinder must rest on the table (axis height ≈ radius).
- **cuboid**: a settled box rests on a face, so it is a yaw and three extents: the minimum-area rectangle of the
  points' footprint (OpenCV) and the top height. Residual: distance to the nearest face.

Support of a model = fraction of points within a tolerance of its surface (the tolerance grows a little with the
object's size), times, for models with a flat top (cuboid, standing cylinder), how well the convex hull of the
points' footprint fills the model's top face (a disk fills 79% of its square: this is what tells a flat gear
from a flat block; an open cup's rim still outlines its whole disk). The
candidate's ``geometry`` is the best-supported model; ``geometry_scores`` are the supports normalised to sum 1.

On a sensor's frame (``noise``, the table's height noise measured by segmentation, above ``noisy_above``; never
on an exact render, so the clean answers are unchanged) three estimates that read extremes become robust ones:

- the *cuboid's faces*: depth noise on the side faces and the lateral jitter at silhouettes put a few points
  2-10 mm outside a box, and the minimum-area rectangle's sides go through those extremes, so the box's own
  faces then miss their points. Each side of the rectangle moves inwards (at most ``edge_search``) to the
  densest band of footprint points (``edge_band`` wide), where the face is; the footprint's fill is still
  measured against the rectangle of all points (a disk must not fill its shrunken box);
- the *top height* is the ``noisy_top_percentile`` of the heights instead of their maximum (noise spreads the top
  face about its height: the maximum sits 1-2 mm above it);
- the *standing cylinder's side* starts ``noisy_side_depth`` tolerances below the top instead of 2 (smoothing
  rounds a flat gear's upper edge; with 2 tolerances only a handful of points, of 160, were left for the circle).

Measured (``lpmtool perception eval --noise kinect``; and on 12 generated scenes that took no part in the choice
of these settings): see docs/PERCEPTION.md.

Whichever ``gd:*`` element runs, the three models are fitted and compared (once per candidate, shared by all
``gd:*`` symbols): ``gd:sphere`` is positive exactly when the sphere is the best-supported model, so an adaptive
configuration with only ``gd:sphere`` gives the same answer as the complete pipeline.
"""

from __future__ import annotations

import cv2
import numpy as np

from lpmtool.symbols.vocabulary import GEOMETRIES

#: Tunables of the geometry fits (metres / counts).
GEOMETRY_PARAMS: dict[str, float] = {
    "max_points": 160,        # evenly strided subsample used for fitting and scoring
    "outline_points": 500,    # subsample for the footprint's hull and minimum-area rectangle
    "hypotheses": 32,         # RANSAC hypotheses per model
    "tolerance": 0.002,       # base inlier distance
    "tolerance_rel": 0.02,    # plus this fraction of the object's largest extent
    "rest_slack": 0.15,       # |centre height - radius| <= this fraction of the radius (resting on the table)
    "width_ratio": (0.38, 0.62),  # radius / visible width of a sphere or cylinder (its silhouette is 2r wide)
    "min_top_fraction": 0.12,  # coverage counts only when at least this fraction of points is on the top face
    "inner_ratio": 0.7,       # an open cylinder's inner wall lies between this fraction of the radius and the rim
    # on a sensor's frame only (see the module docstring)
    "noisy_above": 0.0005,    # table height noise (m) above which the frame is a sensor's (as in segmentation)
    "noisy_top_percentile": 99.0,  # the top height: this percentile of the heights, not their maximum
    "noisy_side_depth": 1.0,  # a standing cylinder's side: points this many tolerances below the top
    "edge_search": 0.006,     # a cuboid side moves inwards at most this far to its densest band of points
    "edge_band": 0.001,       # half-width of that band
    "edge_step": 0.0005,      # step of the search
}


def _subsample(points: np.ndarray, n: int) -> np.ndarray:
    if len(points) <= n:
        return points
    return points[np.linspace(0, len(points) - 1, n).astype(np.int64)]


def _circles_3pt(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres (..., 2) and radii (...) of the circles through triples of 2-D points (NaN when collinear)."""
    ax, ay, bx, by, cx, cy = a[..., 0], a[..., 1], b[..., 0], b[..., 1], c[..., 0], c[..., 1]
    d = 2 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
    with np.errstate(divide="ignore", invalid="ignore"):
        a2, b2, c2 = ax * ax + ay * ay, bx * bx + by * by, cx * cx + cy * cy
        ux = (a2 * (by - cy) + b2 * (cy - ay) + c2 * (ay - by)) / d
        uy = (a2 * (cx - bx) + b2 * (ax - cx) + c2 * (bx - ax)) / d
    centre = np.stack([ux, uy], axis=-1)
    return centre, np.linalg.norm(a - centre, axis=-1)


def _best_hypothesis(res: np.ndarray, inl: np.ndarray, ok: np.ndarray, tol: np.ndarray) -> np.ndarray:
    """Per batch row, the hypothesis with the most inliers, ties to the smaller mean clipped residual."""
    count = inl.sum(-1)
    cost = np.where(inl, res, tol[:, None, None]).mean(-1) / tol[:, None]  # in [0, 1]
    score = np.where(ok, count - 0.5 * cost, -np.inf)
    return np.argmax(score, axis=1)


def _weighted_lstsq(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per batch row, the weighted least-squares solution of ``a x = b`` and whether it was solvable."""
    ata = np.einsum("kn,kni,knj->kij", w, a, a)
    atb = np.einsum("kn,kni,kn->ki", w, a, b)
    det = np.linalg.det(ata)
    ok = np.abs(det) > 1e-18
    ata[~ok] = np.eye(a.shape[-1])
    atb[~ok] = 0.0
    return np.linalg.solve(ata, atb[..., None])[..., 0], ok


def _hull_area(xy: np.ndarray) -> float:
    """Area of the convex hull of 2-D points (the footprint the points outline)."""
    if len(xy) < 3:
        return 0.0
    return float(cv2.contourArea(cv2.convexHull(xy.astype(np.float32))))


def _densest_sides(outline: np.ndarray, rect: tuple, params: dict[str, float]) -> tuple:
    """`rect` (OpenCV ``((cx, cy), (w, h), angle)``, the minimum-area rectangle of `outline`) with each side
    moved inwards, by at most ``edge_search``, to the band of ``edge_band`` holding the most outline points
    (ties: the outermost band): the position of a box face whose extremes are noise."""
    (cx, cy), _, angle = rect
    th = np.radians(angle)
    rot = np.array([[np.cos(th), np.sin(th)], [-np.sin(th), np.cos(th)]])
    local = (outline.astype(np.float64) - (cx, cy)) @ rot.T
    offsets = np.arange(0.0, params["edge_search"] + 1e-9, params["edge_step"])
    lo, hi = np.zeros(2), np.zeros(2)
    for axis in (0, 1):
        for sign, out in ((-1.0, lo), (1.0, hi)):
            x = sign * local[:, axis]
            bands = x.max() - offsets
            counts = (np.abs(x[None, :] - bands[:, None]) < params["edge_band"]).sum(1)
            out[axis] = sign * bands[int(np.argmax(counts))]
    centre = np.array([cx, cy]) + 0.5 * (lo + hi) @ rot
    return (float(centre[0]), float(centre[1])), (float(hi[0] - lo[0]), float(hi[1] - lo[1])), angle


def _fill(hull_area: float, face_area: float) -> float:
    """How much of a model's top face the footprint fills, as a support factor in (0, 1]."""
    if face_area <= 0:
        return 0.0
    return min(1.0, hull_area / face_area / 0.92)


class GeometryDetector:
    """Fits the three models to each candidate and labels it with the best-supported one.

    All candidates of a call are fitted together: points are padded into a (K, N, 3) batch and every RANSAC
    step is one array operation over candidates × hypotheses × points. The hypotheses' random draws are fixed
    per detector (seeded) and scaled to each candidate's point count, so a candidate's answer does not depend
    on which other candidates share its batch (complete and adaptive runs agree).
    """

    def __init__(self, params: dict[str, float] | None = None, seed: int = 0) -> None:
        self.params = {**GEOMETRY_PARAMS, **(params or {})}
        self.seed = seed
        rng = np.random.default_rng(seed)
        m = int(self.params["hypotheses"])
        self._draws = {"sphere": rng.random((m, 4)), "standing": rng.random((m, 3)), "lying": rng.random((m, 3))}

    # -- constraints ---------------------------------------------------------------------------------------
    def _round_ok(self, r, width, top, tol):
        """Radii consistent with the footprint (silhouette 2r wide) and the top height (2r when resting)."""
        lo, hi = self.params["width_ratio"]
        return ((r >= lo * width - tol) & (r <= hi * width + tol)
                & (np.abs(top - 2 * r) <= 2 * self.params["rest_slack"] * r + 2 * tol))

    def _round_feasible(self, width, top, tol):
        """Whether any radius passes `_round_ok` (else the fit cannot succeed and is skipped: same answer)."""
        lo, hi = self.params["width_ratio"]
        slack = self.params["rest_slack"]
        r_lo = np.maximum(lo * width - tol, (top - 2 * tol) / (2 * (1 + slack)))
        r_hi = np.minimum(hi * width + tol, (top + 2 * tol) / (2 * (1 - slack)))
        return r_lo <= r_hi

    # -- models (batched over candidates) ------------------------------------------------------------------
    def _spheres(self, b: dict) -> np.ndarray:
        feasible = self._round_feasible(b["width"], b["top"], b["tol"])
        out = np.zeros(len(b["n"]))
        if feasible.any():  # only candidates whose size allows a resting sphere are fitted
            rows = np.flatnonzero(feasible)
            out[rows] = self._fit_spheres(*(b[key][rows] for key in ("P", "V", "n", "tol", "width", "top")))
        return out

    def _fit_spheres(self, pts, valid, n, tol, width, top) -> np.ndarray:
        k = len(n)
        slack = self.params["rest_slack"]
        ii = np.minimum((self._draws["sphere"][None] * n[:, None, None]).astype(np.int64), n[:, None, None] - 1)
        q = pts[np.arange(k)[:, None, None], ii]  # (K, M, 4, 3)
        a = np.concatenate([q, np.ones((*q.shape[:3], 1))], axis=-1)
        rhs = -(q * q).sum(-1)
        ok = np.abs(np.linalg.det(a)) > 1e-14
        a[~ok] = np.eye(4)
        rhs[~ok] = 0.0
        sol = np.linalg.solve(a, rhs[..., None])[..., 0]
        centre = -0.5 * sol[..., :3]
        r = np.sqrt(np.maximum((centre * centre).sum(-1) - sol[..., 3], 0.0))
        t1, w1, h1 = tol[:, None], width[:, None], top[:, None]
        ok &= (np.abs(centre[..., 2] - r) <= slack * r + t1) & self._round_ok(r, w1, h1, t1)
        diff = pts[:, None] - centre[:, :, None]
        res = np.abs(np.sqrt(np.einsum("kmnd,kmnd->kmn", diff, diff)) - r[..., None])
        inl = (res < tol[:, None, None]) & valid[:, None, :] & ok[..., None]
        best = _best_hypothesis(res, inl, ok, tol)
        rows = np.arange(k)
        c_best, r_best, w = centre[rows, best], r[rows, best], inl[rows, best].astype(float)
        # least-squares refit on the inliers, kept when it still rests on the table and fits the footprint
        sol, solved = _weighted_lstsq(np.concatenate([pts, np.ones((*pts.shape[:2], 1))], -1), -(pts * pts).sum(-1), w)
        c2 = -0.5 * sol[:, :3]
        r2 = np.sqrt(np.maximum((c2 * c2).sum(-1) - sol[:, 3], 0.0))
        accept = (solved & (w.sum(1) >= 4) & (np.abs(c2[:, 2] - r2) <= slack * r2 + tol)
                  & self._round_ok(r2, width, top, tol))
        c_best = np.where(accept[:, None], c2, c_best)
        r_best = np.where(accept, r2, r_best)
        d = np.abs(np.linalg.norm(pts - c_best[:, None], axis=-1) - r_best[:, None])
        support = ((d < tol[:, None]) & valid).sum(1) / n
        return np.where(ok.any(1), support, 0.0)

    def _circles(self, uv: np.ndarray, mask: np.ndarray, tol: np.ndarray, valid_fn, draws: np.ndarray,
                 active: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Batched RANSAC + least-squares circle per row of `uv` (K, N, 2) over the points in `mask`.

        `valid_fn(centre, radius, rows)` says which circles are plausible for the batch rows `rows`."""
        k = len(uv)
        cnt = mask.sum(1)
        use = np.flatnonzero(active & (cnt >= 3))
        c_out, r_out, found = np.zeros((k, 2)), np.zeros(k), np.zeros(k, bool)
        if len(use):
            c_out[use], r_out[use], found[use] = self._fit_circles(uv[use], mask[use], cnt[use], tol[use],
                                                                   lambda c, r: valid_fn(c, r, use), draws)
        return c_out, r_out, found

    def _fit_circles(self, uv, mask, cnt, tol, valid_fn, draws):
        k = len(uv)
        order = np.argsort(~mask, axis=1, kind="stable")  # the masked points first
        ii = np.minimum((draws[None] * cnt[:, None, None]).astype(np.int64), np.maximum(cnt - 1, 0)[:, None, None])
        idx = np.take_along_axis(order, ii.reshape(k, -1), axis=1).reshape(ii.shape)
        rows = np.arange(k)[:, None]
        centre, r = _circles_3pt(uv[rows, idx[..., 0]], uv[rows, idx[..., 1]], uv[rows, idx[..., 2]])
        ok = np.isfinite(r) & np.isfinite(centre).all(-1)
        centre[~ok] = 0.0
        r[~ok] = 0.0
        ok &= valid_fn(centre, r)
        du = uv[:, None, :, 0] - centre[..., 0, None]
        dv = uv[:, None, :, 1] - centre[..., 1, None]
        res = np.abs(np.sqrt(du * du + dv * dv) - r[..., None])
        inl = (res < tol[:, None, None]) & mask[:, None, :] & ok[..., None]
        best = _best_hypothesis(res, inl, ok, tol)
        kk = np.arange(k)
        c_best, r_best, w = centre[kk, best], r[kk, best], inl[kk, best].astype(float)
        sol, solved = _weighted_lstsq(np.concatenate([uv, np.ones((*uv.shape[:2], 1))], -1),
                                      -(uv * uv).sum(-1), w)
        c2 = -0.5 * sol[:, :2]
        r2 = np.sqrt(np.maximum((c2 * c2).sum(-1) - sol[:, 2], 0.0))
        accept = solved & (w.sum(1) >= 3) & valid_fn(c2[:, None], r2[:, None])[:, 0]
        c_best = np.where(accept[:, None], c2, c_best)
        r_best = np.where(accept, r2, r_best)
        return c_best, r_best, ok.any(1)

    def _cylinders(self, b: dict) -> np.ndarray:
        pts, valid, n, tol, top = b["P"], b["V"], b["n"], b["tol"], b["top"]
        lo, hi = self.params["width_ratio"]
        slack = self.params["rest_slack"]
        w, h, ang = b["rect_w"], b["rect_h"], b["rect_angle"]
        width = np.maximum(w, h)
        t1, z = tol[:, None], pts[..., 2]
        # standing: axis = z, cap = the top face
        side = valid & (z < top[:, None] - b["side_depth"][:, None] * t1)
        c, r, found = self._circles(
            pts[..., :2], side, tol,
            lambda c, r, rows: (r >= lo * width[rows, None] - t1[rows]) & (r <= hi * width[rows, None] + t1[rows]),
            self._draws["standing"], np.ones(len(n), bool))
        radial = np.hypot(pts[..., 0] - c[:, 0, None], pts[..., 1] - c[:, 1, None])
        r1 = r[:, None]
        d = np.minimum(np.abs(radial - r1), np.abs(z - top[:, None]) + np.maximum(radial - r1, 0.0))
        # an open cylinder (a cup) also shows its inner wall: a concentric ring inside the rim
        inner = valid & (radial < r1 - t1) & (radial > self.params["inner_ratio"] * r1) & (z < top[:, None] - t1)
        has_inner = inner.sum(1) >= 3
        if has_inner.any():
            r_in = np.full(len(n), np.nan)
            r_in[has_inner] = np.nanmedian(np.where(inner[has_inner], radial[has_inner], np.nan), axis=1)
            wall = has_inner[:, None] & (z < top[:, None])
            d = np.where(wall, np.minimum(d, np.abs(radial - np.nan_to_num(r_in)[:, None])), d)
        standing = ((d < t1) & valid).sum(1) / n
        flat_top = ((np.abs(z - top[:, None]) < t1) & valid).sum(1) >= self.params["min_top_fraction"] * n
        fill = np.array([_fill(hh, np.pi * rr * rr) for hh, rr in zip(b["hull"], r, strict=True)])
        standing = np.where(found, np.where(flat_top, standing * fill, standing), 0.0)
        # lying: axis along the footprint's longer side, resting on the table (axis height = radius)
        theta = np.radians(ang) + np.where(w >= h, 0.0, np.pi / 2)
        axis = np.stack([np.cos(theta), np.sin(theta)], -1)
        across = np.stack([-axis[:, 1], axis[:, 0]], -1)
        s = np.einsum("knj,kj->kn", pts[..., :2], axis)
        uv = np.stack([np.einsum("knj,kj->kn", pts[..., :2], across), z], -1)
        smin = np.where(valid, s, np.inf).min(1)[:, None]
        smax = np.where(valid, s, -np.inf).max(1)[:, None]
        body = valid & (s > smin + 2 * t1) & (s < smax - 2 * t1)
        aw = np.minimum(w, h)[:, None]

        def lying_ok(c, r, rows):
            tt, a1 = t1[rows], aw[rows]
            return ((np.abs(c[..., 1] - r) <= slack * r + tt) & (r >= lo * a1 - tt) & (r <= hi * a1 + tt)
                    & (np.abs(top[rows, None] - 2 * r) <= 2 * slack * r + 2 * tt))

        feasible = self._round_feasible(np.minimum(w, h), top, tol)
        c, r, found = self._circles(uv, body, tol, lying_ok, self._draws["lying"], feasible)
        radial = np.hypot(uv[..., 0] - c[:, 0, None], uv[..., 1] - c[:, 1, None])
        r1 = r[:, None]
        d = np.minimum(np.abs(radial - r1),
                       np.minimum(np.abs(s - smin), np.abs(s - smax)) + np.maximum(radial - r1, 0.0))
        lying = np.where(found, ((d < t1) & valid).sum(1) / n, 0.0)
        return np.maximum(standing, lying)

    def _cuboids(self, b: dict) -> np.ndarray:
        pts, valid, n, tol, top = b["P"], b["V"], b["n"], b["tol"], b["top"]
        theta = np.radians(b["box_angle"])  # the rectangle, or on a sensor's frame its densest sides
        cos, sin = np.cos(theta), np.sin(theta)
        rot = np.stack([np.stack([cos, sin], -1), np.stack([-sin, cos], -1)], 1)  # table -> box, (K, 2, 2)
        local = np.einsum("kij,knj->kni", rot, pts[..., :2] - b["box_centre"][:, None])
        half = np.stack([b["box_w"], b["box_h"]], -1)[:, None] / 2
        t1, z = tol[:, None], pts[..., 2]
        d = np.minimum(np.min(np.abs(np.abs(local) - half), axis=-1), np.abs(z - top[:, None]))
        support = ((d < t1) & valid).sum(1) / n
        flat_top = ((np.abs(z - top[:, None]) < t1) & valid).sum(1) >= self.params["min_top_fraction"] * n
        fill = np.array([_fill(hh, ww * hh2) for hh, ww, hh2 in zip(b["hull"], b["rect_w"], b["rect_h"],
                                                                    strict=True)])
        return np.where(flat_top, support * fill, support)

    # -- element ----------------------------------------------------------------------------------------
    def _batch(self, sets: list[np.ndarray], noise: float = 0.0) -> dict:
        n_max = int(self.params["max_points"])
        noisy = noise > self.params["noisy_above"]
        k = len(sets)
        pts = np.zeros((k, n_max, 3))
        valid = np.zeros((k, n_max), bool)
        out = {key: np.zeros(k) for key in ("n", "tol", "top", "hull", "rect_w", "rect_h", "rect_angle",
                                            "box_w", "box_h", "box_angle")}
        out["rect_centre"] = np.zeros((k, 2))
        out["box_centre"] = np.zeros((k, 2))
        for i, full in enumerate(sets):
            p = _subsample(full, n_max)
            pts[i, : len(p)] = p
            pts[i, len(p):] = p[0]
            valid[i, : len(p)] = True
            outline = _subsample(full[:, :2], int(self.params["outline_points"])).astype(np.float32)
            rect = cv2.minAreaRect(outline)
            (cx, cy), (w, h), ang = rect
            box = _densest_sides(outline, rect, self.params) if noisy else rect
            size = float(np.max(p.max(0) - p.min(0)))
            out["n"][i] = len(p)
            out["tol"][i] = self.params["tolerance"] + self.params["tolerance_rel"] * size
            out["top"][i] = (float(np.percentile(full[:, 2], self.params["noisy_top_percentile"])) if noisy
                             else float(p[:, 2].max()))
            out["hull"][i] = _hull_area(outline)
            out["rect_w"][i], out["rect_h"][i], out["rect_angle"][i] = w, h, ang
            out["rect_centre"][i] = (cx, cy)
            out["box_w"][i], out["box_h"][i], out["box_angle"][i] = box[1][0], box[1][1], box[2]
            out["box_centre"][i] = box[0]
        out["n"] = out["n"].astype(np.int64)
        out["side_depth"] = np.full(k, self.params["noisy_side_depth"] if noisy else 2.0)
        out.update(P=pts, V=valid, width=np.maximum(out["rect_w"], out["rect_h"]))
        return out

    def supports(self, local_point_sets, noise: float = 0.0) -> np.ndarray:
        """(K, 3) support of sphere, cylinder, cuboid (the order of `GEOMETRIES`) per candidate; `noise` is the
        frame's table height noise (m), which switches on the robust estimates of a sensor's frame."""
        sets = [np.asarray(p, dtype=np.float64) for p in local_point_sets]
        if not sets:
            return np.zeros((0, 3))
        b = self._batch(sets, noise)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.stack([self._spheres(b), self._cylinders(b), self._cuboids(b)], axis=1)

    def classify(self, local_points: np.ndarray, noise: float = 0.0) -> dict:
        """``{"geometry": best model, "geometry_scores": {model: normalised support}}`` of one candidate."""
        return self([local_points], noise)[0]

    def __call__(self, local_point_sets, noise: float = 0.0) -> list[dict]:
        sets = [np.asarray(p, dtype=np.float64) for p in local_point_sets]
        out: list[dict] = [{} for _ in sets]
        fit = [i for i, p in enumerate(sets) if len(p) >= 8]
        for i in set(range(len(sets))) - set(fit):  # too few points to tell: the most generic model
            out[i] = {"geometry": "cuboid", "geometry_scores": dict.fromkeys(GEOMETRIES, round(1 / 3, 4))}
        if fit:
            for i, row in zip(fit, self.supports([sets[i] for i in fit], noise), strict=True):
                total = float(row.sum())
                best = GEOMETRIES[int(np.argmax(row))] if total > 0 else "cuboid"  # ties: the listed order
                scores = {g: round(float(v) / total, 4) if total > 0 else round(1 / 3, 4)
                          for g, v in zip(GEOMETRIES, row, strict=True)}
                out[i] = {"geometry": best, "geometry_scores": scores}
        return out
