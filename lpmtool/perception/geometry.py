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
    "max_points": 250,        # evenly strided subsample used for fitting and scoring
    "outline_points": 1000,   # subsample for the footprint's hull and minimum-area rectangle
    "hypotheses": 48,         # RANSAC hypotheses per model
    "tolerance": 0.002,       # base inlier distance
    "tolerance_rel": 0.02,    # plus this fraction of the object's largest extent
    "rest_slack": 0.15,       # |centre height - radius| <= this fraction of the radius (resting on the table)
    "width_ratio": (0.38, 0.62),  # radius / visible width of a sphere or cylinder (its silhouette is 2r wide)
    "min_top_fraction": 0.12,  # coverage counts only when at least this fraction of points is on the top face
    "inner_ratio": 0.7,       # an open cylinder's inner wall lies between this fraction of the radius and the rim
}


def _subsample(points: np.ndarray, n: int) -> np.ndarray:
    if len(points) <= n:
        return points
    return points[np.linspace(0, len(points) - 1, n).astype(np.int64)]


def _circles_3pt(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres (M, 2) and radii (M,) of the circles through triples of 2-D points (NaN when collinear)."""
    ax, ay, bx, by, cx, cy = a[:, 0], a[:, 1], b[:, 0], b[:, 1], c[:, 0], c[:, 1]
    d = 2 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
    with np.errstate(divide="ignore", invalid="ignore"):
        a2, b2, c2 = ax * ax + ay * ay, bx * bx + by * by, cx * cx + cy * cy
        ux = (a2 * (by - cy) + b2 * (cy - ay) + c2 * (ay - by)) / d
        uy = (a2 * (cx - bx) + b2 * (ax - cx) + c2 * (bx - ax)) / d
    centre = np.stack([ux, uy], axis=1)
    return centre, np.linalg.norm(a - centre, axis=1)


def _circle_lsq(p: np.ndarray) -> tuple[np.ndarray, float]:
    """Kåsa least-squares circle of 2-D points."""
    a = np.column_stack([p, np.ones(len(p))])
    sol, *_ = np.linalg.lstsq(a, -(p * p).sum(1), rcond=None)
    centre = -0.5 * sol[:2]
    return centre, float(np.sqrt(max(centre @ centre - sol[2], 0.0)))


def _sphere_lsq(p: np.ndarray) -> tuple[np.ndarray, float]:
    a = np.column_stack([p, np.ones(len(p))])
    sol, *_ = np.linalg.lstsq(a, -(p * p).sum(1), rcond=None)
    centre = -0.5 * sol[:3]
    return centre, float(np.sqrt(max(centre @ centre - sol[3], 0.0)))


def _best(residuals: np.ndarray, tol: float) -> int:
    """Index of the hypothesis (rows of residuals) with the most inliers, ties to the smaller mean residual."""
    inl = residuals < tol
    count = inl.sum(1)
    cost = np.where(inl, residuals, tol).mean(1)
    return int(np.lexsort((cost, -count))[0])


def _hull_area(xy: np.ndarray) -> float:
    """Area of the convex hull of 2-D points (the footprint the points outline)."""
    if len(xy) < 3:
        return 0.0
    return float(cv2.contourArea(cv2.convexHull(xy.astype(np.float32))))


def _fill(hull_area: float, face_area: float) -> float:
    """How much of a model's top face the footprint fills, as a support factor in (0, 1]."""
    if face_area <= 0:
        return 0.0
    return min(1.0, hull_area / face_area / 0.92)


class GeometryDetector:
    """Fits the three models to each candidate and labels it with the best-supported one."""

    def __init__(self, params: dict[str, float] | None = None, seed: int = 0) -> None:
        self.params = {**GEOMETRY_PARAMS, **(params or {})}
        self.seed = seed

    # -- models -----------------------------------------------------------------------------------------
    def _round_ok(self, r: np.ndarray, width: float, top: float, tol: float) -> np.ndarray:
        """Radii consistent with the footprint (silhouette 2r wide) and the top height (2r when resting)."""
        lo, hi = self.params["width_ratio"]
        return ((r >= lo * width - tol) & (r <= hi * width + tol)
                & (np.abs(top - 2 * r) <= 2 * self.params["rest_slack"] * r + 2 * tol))

    def _round_feasible(self, width: float, top: float, tol: float) -> bool:
        """Whether any radius passes `_round_ok` (else the fit cannot succeed and is skipped: same answer)."""
        lo, hi = self.params["width_ratio"]
        slack = self.params["rest_slack"]
        r_lo = max(lo * width - tol, (top - 2 * tol) / (2 * (1 + slack)))
        r_hi = min(hi * width + tol, (top + 2 * tol) / (2 * (1 - slack)))
        return r_lo <= r_hi

    def fit_sphere(self, p: np.ndarray, tol: float, rng: np.random.Generator, width: float) -> float:
        if not self._round_feasible(width, float(p[:, 2].max()), tol):
            return 0.0
        m = int(self.params["hypotheses"])
        idx = rng.integers(0, len(p), size=(m, 4))
        q = p[idx]  # (m, 4, 3)
        a = np.concatenate([q, np.ones((m, 4, 1))], axis=2)
        rhs = -(q * q).sum(2)
        ok = np.abs(np.linalg.det(a)) > 1e-14
        if not ok.any():
            return 0.0
        sol = np.linalg.solve(a[ok], rhs[ok][..., None])[..., 0]
        centre = -0.5 * sol[:, :3]
        r = np.sqrt(np.maximum((centre * centre).sum(1) - sol[:, 3], 0.0))
        top = float(p[:, 2].max())
        slack = self.params["rest_slack"]
        plausible = (np.abs(centre[:, 2] - r) <= slack * r + tol) & self._round_ok(r, width, top, tol)
        if not plausible.any():
            return 0.0
        centre, r = centre[plausible], r[plausible]
        diff = p[None] - centre[:, None]
        res = np.abs(np.sqrt(np.einsum("mnk,mnk->mn", diff, diff)) - r[:, None])
        k = _best(res, tol)
        centre_k, r_k = centre[k], float(r[k])
        inl = res[k] < tol
        if inl.sum() >= 4:
            c2, r2 = _sphere_lsq(p[inl])
            if abs(c2[2] - r2) <= slack * r2 + tol and self._round_ok(np.array([r2]), width, top, tol)[0]:
                centre_k, r_k = c2, r2
        d = np.abs(np.linalg.norm(p - centre_k, axis=1) - r_k)
        return float((d < tol).mean())

    def _fit_circle(self, uv: np.ndarray, tol: float, rng: np.random.Generator,
                    valid) -> tuple[np.ndarray, float] | None:
        if len(uv) < 3:
            return None
        m = int(self.params["hypotheses"])
        idx = rng.integers(0, len(uv), size=(m, 3))
        centre, r = _circles_3pt(uv[idx[:, 0]], uv[idx[:, 1]], uv[idx[:, 2]])
        ok = np.isfinite(r) & np.isfinite(centre).all(1)
        ok[ok] = valid(centre[ok], r[ok])
        if not ok.any():
            return None
        centre, r = centre[ok], r[ok]
        res = np.abs(np.hypot(uv[None, :, 0] - centre[:, None, 0], uv[None, :, 1] - centre[:, None, 1]) - r[:, None])
        k = _best(res, tol)
        inl = res[k] < tol
        if inl.sum() >= 3:
            c2, r2 = _circle_lsq(uv[inl])
            if valid(c2[None], np.array([r2]))[0]:
                return c2, r2
        return centre[k], float(r[k])

    def fit_cylinder(self, p: np.ndarray, tol: float, rng: np.random.Generator,
                     rect: tuple, hull: float) -> float:
        best = 0.0
        (_, _), (w, h), ang = rect
        ztop = float(p[:, 2].max())
        lo, hi = self.params["width_ratio"]
        width = max(w, h)
        # standing: axis = z, cap = the top face
        side = p[p[:, 2] < ztop - 2 * tol]
        circ = None
        if len(side) >= 3:
            circ = self._fit_circle(side[:, :2], tol, rng,
                                    lambda c, r: (r >= lo * width - tol) & (r <= hi * width + tol))
        if circ is not None:
            c, r = circ
            radial = np.linalg.norm(p[:, :2] - c, axis=1)
            d_side = np.abs(radial - r)
            d_cap = np.abs(p[:, 2] - ztop) + np.maximum(radial - r, 0.0)
            d = np.minimum(d_side, d_cap)
            # an open cylinder (a cup) also shows its inner wall: a concentric ring inside the rim
            inner = (radial < r - tol) & (radial > self.params["inner_ratio"] * r) & (p[:, 2] < ztop - tol)
            if inner.sum() >= 3:
                r_in = float(np.median(radial[inner]))
                d = np.minimum(d, np.where(p[:, 2] < ztop, np.abs(radial - r_in), np.inf))
            support = float((d < tol).mean())
            if np.sum(np.abs(p[:, 2] - ztop) < tol) >= self.params["min_top_fraction"] * len(p):
                support *= _fill(hull, np.pi * r * r)
            best = max(best, support)
        # lying: axis along the footprint's longer side, resting on the table (axis height = radius)
        theta = np.radians(ang) + (0.0 if w >= h else np.pi / 2)
        axis = np.array([np.cos(theta), np.sin(theta)])
        across = np.array([-axis[1], axis[0]])
        s = p[:, :2] @ axis
        uv = np.column_stack([p[:, :2] @ across, p[:, 2]])
        smin, smax = float(s.min()), float(s.max())
        body = (s > smin + 2 * tol) & (s < smax - 2 * tol)
        across_width = min(w, h)
        slack = self.params["rest_slack"]

        def lying_ok(c: np.ndarray, r: np.ndarray) -> np.ndarray:
            return ((np.abs(c[:, 1] - r) <= slack * r + tol) & (r >= lo * across_width - tol)
                    & (r <= hi * across_width + tol) & (np.abs(ztop - 2 * r) <= 2 * slack * r + 2 * tol))

        feasible = self._round_feasible(across_width, ztop, tol)
        circ = self._fit_circle(uv[body], tol, rng, lying_ok) if feasible and body.sum() >= 3 else None
        if circ is not None:
            c, r = circ
            radial = np.linalg.norm(uv - c, axis=1)
            d_side = np.abs(radial - r)
            d_cap = np.minimum(np.abs(s - smin), np.abs(s - smax)) + np.maximum(radial - r, 0.0)
            best = max(best, float((np.minimum(d_side, d_cap) < tol).mean()))
        return best

    def fit_cuboid(self, p: np.ndarray, tol: float, rect: tuple, hull: float) -> float:
        (cx, cy), (w, h), ang = rect
        theta = np.radians(ang)
        rot = np.array([[np.cos(theta), np.sin(theta)], [-np.sin(theta), np.cos(theta)]])  # table -> box
        half = np.array([w, h]) / 2
        ztop = float(p[:, 2].max())
        local = (p[:, :2] - [cx, cy]) @ rot.T
        d_sides = np.min(np.abs(np.abs(local) - half), axis=1)
        d_top = np.abs(p[:, 2] - ztop)
        support = float((np.minimum(d_sides, d_top) < tol).mean())
        if np.sum(np.abs(p[:, 2] - ztop) < tol) >= self.params["min_top_fraction"] * len(p):
            support *= _fill(hull, w * h)
        return support

    # -- element ----------------------------------------------------------------------------------------
    def classify(self, local_points: np.ndarray) -> dict:
        """``{"geometry": best model, "geometry_scores": {model: normalised support}}`` of one candidate."""
        p = _subsample(np.asarray(local_points, dtype=np.float64), int(self.params["max_points"]))
        rng = np.random.default_rng(self.seed)
        size = float(np.max(p.max(0) - p.min(0))) if len(p) else 0.0
        tol = self.params["tolerance"] + self.params["tolerance_rel"] * size
        if len(p) < 8:
            scores = dict.fromkeys(GEOMETRIES, 1.0 / len(GEOMETRIES))
            return {"geometry": "cuboid", "geometry_scores": scores}
        full = np.asarray(local_points, dtype=np.float64)
        outline = _subsample(full[:, :2], int(self.params["outline_points"])).astype(np.float32)
        rect = cv2.minAreaRect(outline)
        hull = _hull_area(outline)
        width = float(max(rect[1]))
        support = {
            "sphere": self.fit_sphere(p, tol, rng, width),
            "cylinder": self.fit_cylinder(p, tol, rng, rect, hull),
            "cuboid": self.fit_cuboid(p, tol, rect, hull),
        }
        total = sum(support.values()) or 1.0
        best = max(GEOMETRIES, key=lambda g: (support[g], -GEOMETRIES.index(g)))
        return {"geometry": best, "geometry_scores": {g: round(support[g] / total, 4) for g in GEOMETRIES}}

    def __call__(self, local_point_sets) -> list[dict]:
        return [self.classify(p) for p in local_point_sets]
