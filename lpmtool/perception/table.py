"""The table: the highest well-supported horizontal surface, fitted by seeded RANSAC and least squares, and its
frame (steps 1–3 of `lpmtool.perception.segmentation`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lpmtool.errors import WorkFailed
from lpmtool.observation import Observation
from lpmtool.perception.cloud import PointCloud, camera_constants, camera_rays
from lpmtool.perception.segmentation_params import SEGMENTATION_PARAMS


@dataclass(frozen=True)
class TablePlane:
    """The table found by RANSAC and its frame.

    ``rotation`` (3×3) maps world vectors to table-frame vectors (rows are the table axes in world
    coordinates), ``origin`` is the table-frame origin in world coordinates; ``x_range``/``y_range`` the table's
    extent in the table frame.
    """

    normal: np.ndarray
    offset: float  # plane: normal · p + offset = 0 (world frame)
    origin: np.ndarray
    rotation: np.ndarray
    x_range: tuple[float, float]
    y_range: tuple[float, float]
    inliers: int
    noise: float = 0.0  # robust standard deviation (m) of the table points' heights: the sensor's axial noise

    def to_table(self, points: np.ndarray) -> np.ndarray:
        """World-frame points (N, 3) in the table frame."""
        return (points - self.origin) @ self.rotation.T

    def to_world(self, points: np.ndarray) -> np.ndarray:
        return points @ self.rotation + self.origin


def _horizontal_surface(z: np.ndarray, params: dict[str, float]) -> float:
    """Height of the highest well-supported horizontal surface (the table), from a histogram of heights."""
    step = params["height_bin"]
    lo, hi = float(np.min(z)), float(np.max(z))
    if hi - lo < step:
        return 0.5 * (lo + hi)
    bins = np.arange(lo, hi + step, step)
    counts, edges = np.histogram(z, bins=bins)
    # a plane spread over two bins should not lose to a plane that happens to sit in one
    smooth = counts + np.r_[counts[1:], 0] // 2 + np.r_[0, counts[:-1]] // 2
    strong = np.flatnonzero(smooth >= params["peak_fraction"] * smooth.max())
    top = strong.max()
    return float(0.5 * (edges[top] + edges[top + 1]))


def fit_table(cloud: PointCloud, params: dict[str, float] | None = None) -> TablePlane:
    """The table plane (RANSAC + least squares) and frame; `WorkFailed` when there is no table-like plane."""
    pts = cloud.points
    return _fit_table(pts[:, 2], lambda rows: pts[rows], {**SEGMENTATION_PARAMS, **(params or {})})


def _sample_grid(camera, step: int) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices of every `step`-th pixel of every `step`-th row (raster order) and their rays (N × 3, world),
    kept per camera."""
    def make(centre: np.ndarray, rays: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        grid = (np.arange(0, camera.height, step)[:, None] * camera.width
                + np.arange(0, camera.width, step)[None, :]).ravel()
        return grid, np.ascontiguousarray(rays[grid])

    return camera_constants(camera, f"sample_grid:{step}", make)


def _fit_table_sample(observation: Observation, step: int, p: dict[str, float]) -> TablePlane:
    """`fit_table` on the back-projection of the sample grid (`_sample_grid`), computing the full points of the
    few the plane is fitted on only: the heights of all of them are the z component of `points_at`, and the
    chosen rows are back-projected as `points_at` does (the same float64 operations, on the grid's own copy of
    its rays: a compact array instead of gathers all over the image's)."""
    grid, rays = _sample_grid(observation.camera, step)
    d = np.asarray(observation.depth)[::step, ::step].ravel()  # = depth.ravel()[grid]
    with np.errstate(invalid="ignore"):
        ok = (d > 0) & (d < observation.camera.far * 0.999)
    centre, _ = camera_rays(observation.camera)
    if not ok.all():  # an exact render has a depth at every sample
        d, rays = d[ok], rays[ok]
    z = d.astype(np.float64)
    heights = centre[2] + z * rays[:, 2]
    return _fit_table(heights, lambda rows: centre + z[rows][:, None] * rays[rows], p)


def ransac_plane(points: np.ndarray, threshold: float, iterations: int, seed: int = 0,
                 score_points: int = 500) -> tuple[np.ndarray, float, int]:
    """RANSAC plane fit: (unit normal, offset, inliers) with ``normal · x + offset = 0`` the plane through three
    of `points` that has the most points within `threshold` of it.

    `iterations` hypotheses, each through three points drawn with a generator seeded by `seed` (the same points
    always give the same plane), all scored at once: one (S × iterations) distance matrix over an evenly strided
    subset of at most `score_points` points (counting inliers on 500 points ranks hypotheses well enough: the
    winner only seeds the least-squares refinement on every point, which reaches the same plane from any good one). Degenerate (collinear) triples
    are skipped; the first best hypothesis wins. The inlier count is over all points."""
    pts = np.asarray(points, dtype=np.float64)
    n = len(pts)
    if n < 3:
        raise WorkFailed("no table found: fewer than 3 points for RANSAC")
    triples = np.random.default_rng(seed).integers(0, n, size=(int(iterations), 3))
    a = pts[triples[:, 0]]
    normals = _cross(pts[triples[:, 1]] - a, pts[triples[:, 2]] - a)
    length = np.sqrt(np.einsum("ij,ij->i", normals, normals))
    ok = length > 1e-12
    if not ok.any():
        raise WorkFailed("no table found: the RANSAC points are collinear")
    normals = normals[ok] / length[ok, None]
    offsets = -np.einsum("ij,ij->i", normals, a[ok])
    sample = pts[:: max(1, -(-n // score_points))]
    dist = normals @ sample.T  # (hypotheses, S): each row contiguous, so the count is a row sum
    dist += offsets[:, None]
    np.abs(dist, out=dist)
    # row sums of a 0/1 byte matrix; 16-bit counters hold them exactly (at most `score_points` < 2^16 a row)
    counts = (dist < threshold).view(np.uint8).sum(axis=1, dtype=np.uint16 if len(sample) < 1 << 16 else np.int64)
    best = int(np.argmax(counts))
    normal, offset = normals[best], float(offsets[best])
    return normal, offset, int(np.count_nonzero(np.abs(pts @ normal + offset) < threshold))


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``np.cross`` of 3-vectors (or rows of 3-vectors), by the same float64 products and differences, without its
    per-call overhead."""
    u0, u1, u2 = u[..., 0], u[..., 1], u[..., 2]
    v0, v1, v2 = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0], axis=-1)


def _fit_table(heights: np.ndarray, points_of, p: dict[str, float]) -> TablePlane:
    """The fit on sample points given by their world heights and a function from sample rows to their points."""
    if len(heights) < 100:
        raise WorkFailed("no table found: fewer than 100 valid depth points")
    level = _horizontal_surface(heights, p)
    rows = np.flatnonzero(np.abs(heights - level) < p["crop_half_height"])
    if len(rows) > p["ransac_points"]:
        rows = rows[:: int(np.ceil(len(rows) / p["ransac_points"]))]
    near = points_of(rows)
    if len(near) < 50:
        raise WorkFailed("no table found: no horizontal surface with enough points")
    normal, offset, inliers = ransac_plane(near, p["ransac_threshold"], int(p["ransac_iterations"]))
    if inliers < 50:
        raise WorkFailed("no table found: RANSAC found no plane")
    # least-squares refinement on the points near the RANSAC plane (deterministic, sub-millimetre)
    for _ in range(2):
        scale = np.linalg.norm(normal)
        normal, offset = normal / scale, offset / scale
        close = near[np.abs(near @ normal + offset) < p["ransac_threshold"]]
        centre = close.mean(axis=0)
        _, _, vt = np.linalg.svd(close - centre, full_matrices=False)
        normal = vt[2]
        offset = -float(normal @ centre)
    if normal[2] < 0:
        normal, offset = -normal, -offset
    if normal[2] < p["min_normal_z"]:
        raise WorkFailed(f"no table found: the dominant plane is tilted {np.degrees(np.arccos(normal[2])):.0f}° "
                         "from horizontal")
    x_axis = np.array([1.0, 0.0, 0.0]) - normal[0] * normal
    x_axis /= np.linalg.norm(x_axis)
    y_axis = _cross(normal, x_axis)
    rotation = np.stack([x_axis, y_axis, normal])
    origin = -offset * normal  # the world origin projected onto the plane
    local = (near - origin) @ rotation.T
    on_table = np.abs(local[:, 2]) < p["table_tolerance"]
    if on_table.sum() < 50:
        raise WorkFailed("no table found: too few points on the fitted plane")
    q = p["extent_percentile"]
    (x0, y0), (x1, y1) = np.percentile(local[on_table, :2], [q, 100 - q], axis=0).tolist()  # per column
    xr, yr = (x0, x1), (y0, y1)
    return TablePlane(normal=normal, offset=offset, origin=origin, rotation=rotation, x_range=xr, y_range=yr,
                      inliers=int(on_table.sum()), noise=_height_noise(local[:, 2], p))


def _height_noise(heights: np.ndarray, p: dict[str, float]) -> float:
    """Robust standard deviation (1.4826 · MAD) of table heights within ``crop_half_height`` of the plane."""
    h = heights[np.abs(heights) < p["crop_half_height"]]
    return float(1.4826 * np.median(np.abs(h - np.median(h)))) if len(h) else 0.0
