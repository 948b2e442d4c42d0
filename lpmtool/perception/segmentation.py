"""Table-top segmentation: the table plane by RANSAC, then the points above it clustered into candidates.

Steps (all from the depth image and the camera; nothing else):

1. *Crop.* Horizontal surfaces show as peaks in the histogram of point heights (world +z is gravity-up, known
   from the camera's extrinsics). The table is the highest well-supported peak: the floor is lower, object tops
   are small. Only points within a few centimetres of that height go to RANSAC, so the floor cannot win and
   RANSAC sees a few thousand points instead of the whole image.
2. *Plane.* RANSAC (`ransac_plane`: seeded three-point hypotheses, scored by their inlier count), refined by
   least squares on its inliers. (Open3D's ``segment_plane`` is not used: it runs its hypotheses on several
   threads, and with the same seed and points it returns different planes from call to call; on a noisy frame
   that changed which pixels were above the table.) Everything later is
   expressed in the *table frame*: z along the fitted normal (up), x the world x projected onto the plane, origin
   the world origin projected onto the plane. Here the table top is z = 0 in the world frame, so the two frames
   coincide to sub-millimetre; nothing assumes it.
3. *Table extent.* Robust percentiles of the table inliers' x and y (table frame).
4. *Candidates.* Points a few millimetres above the plane and inside the table's extent, grouped by
   image-space connectivity: two neighbouring pixels (4-neighbourhood) belong together when their 3-D points are
   closer than a threshold. This is DBSCAN restricted to image neighbours: it separates objects at depth
   discontinuities (occlusions) and by gaps on the table, runs in a few milliseconds at full resolution and
   gives each candidate its exact pixels. Tiny components (sensor speckle) are dropped. The neighbour distance
   is computed exactly from the depth image (no point grid), and the pixels on a cut link are re-attached
   sparsely, so the cost is a few array passes over the object rows plus work proportional to the boundaries.

Candidate ids are ``c1``..``cK`` in raster order of each candidate's first pixel: deterministic for a given
observation, with no meaning beyond that.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from lpmtool.errors import WorkFailed
from lpmtool.observation import Observation, snap_depth
from lpmtool.perception.cloud import (
    PointCloud,
    back_project,
    camera_constants,
    camera_rays,
    points_at,
    validate_observation,
)

#: Tunables of segmentation, as data (metres unless said otherwise).
SEGMENTATION_PARAMS: dict[str, float] = {
    "height_bin": 0.005,          # histogram bin for the horizontal-surface search
    "peak_fraction": 0.3,         # a surface must hold this fraction of the biggest peak's points
    "crop_half_height": 0.02,     # points within ± this of the peak go to RANSAC
    "sample_stride": 3,           # the plane is fitted on every 3rd pixel of every 3rd row
    "ransac_points": 3000,        # at most this many (evenly strided) points go to RANSAC (least squares refines)
    "ransac_threshold": 0.004,
    "ransac_iterations": 300,
    "min_normal_z": 0.9,          # the table plane must be near-horizontal (cos of the tilt)
    "table_tolerance": 0.005,     # |height| below this = table
    "min_height": 0.004,          # object points are at least this far above the plane
    "max_height": 0.6,            # and at most this far (ignores things hanging over the table)
    "extent_percentile": 0.5,     # table extent = [p, 100 - p] percentiles of the table points
    "extent_margin": 0.01,
    "link_distance": 0.012,       # neighbouring pixels closer than this in 3-D are linked
    "min_pixels": 30,             # components smaller than this are speckle
    "noisy_min_pixels": 60,       # on a sensor's frame (smoothing ran): shadows and holes chip off bigger bits
    # depth conditioning (`condition_depth`), for sensor frames; a no-op on exact renders
    "smooth_above": 0.0005,       # edge-preserving smoothing runs when the table's height noise exceeds this
    "smooth_median": 3,           # median filter: pixel window (0 = none)
    "smooth_diameter": 5,         # bilateral filter: pixel window
    "smooth_range": 0.003,        # bilateral filter: depth difference (m) that halves a neighbour's weight ~
    "smooth_space": 2.0,          # bilateral filter: spatial sigma (pixels)
    "flying_jump": 0.02,          # a pixel this far (× depth in m, at least at 0.5 m) from both neighbours on
                                  # a row or column, and between them, is a flying pixel
    "fill_passes": 3,             # holes up to 2 × this many pixels across are filled (farthest neighbour)
    "rim_passes": 2,              # on a sensor's frame, rim pixels coloured like the table leave a candidate
                                  # (this many passes: the lateral jitter reaches about 2 px)
    "noise_heights": 5.0,         # object points are at least this many table-noise sigmas above the plane
    "lazy_points": 1,             # back-project a candidate's points when an element first needs them (0: all
                                  # pixels above the table at once, before clustering: the same points)
}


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


class Candidate:
    """One object candidate: its image pixels (flat indices) and its points (world and table frame).

    The points are back-projected when first asked for (`points_of`, the segmentation's observation and
    table), so a configuration whose elements on a candidate read its pixels only (colour) never pays for its
    points; they are the rows that back-projecting every pixel above the table at once gives."""

    def __init__(self, id: str, pixels: np.ndarray, points: np.ndarray | None = None,
                 local: np.ndarray | None = None, *, points_of=None) -> None:
        self.id = id
        self.pixels = pixels
        self._points, self._local, self._points_of = points, local, points_of
        self.cache: dict = {}  # shared per-candidate work (e.g. the oriented box)

    @property
    def points(self) -> np.ndarray:
        """World-frame points (N, 3)."""
        if self._points is None:
            self._points, self._local = self._points_of(self.pixels)
        return self._points

    @property
    def local(self) -> np.ndarray:
        """Table-frame points (N, 3)."""
        if self._local is None:
            self._points, self._local = self._points_of(self.pixels)
        return self._local

    @property
    def has_points(self) -> bool:
        """Have the points been back-projected yet (the pipeline times that on its own, `points_s`)?"""
        return self._local is not None

    def __len__(self) -> int:
        return len(self.pixels)

    def __repr__(self) -> str:
        return f"Candidate(id={self.id!r}, pixels={len(self.pixels)})"


@dataclass
class Segmentation:
    table: TablePlane
    candidates: list[Candidate]
    above: np.ndarray  # flat indices of the pixels above the table (before clustering and speckle removal)
    shape: tuple[int, int]
    filter_timings: dict[str, float] = field(default_factory=dict)  # seconds per depth filter (`condition_depth`)
    depth: np.ndarray | None = field(default=None, repr=False)  # the depth after `condition_depth`
    points_of: object = field(default=None, repr=False)  # pixels -> (world points, table-frame points)

    @property
    def cloud(self) -> PointCloud:
        """The points above the table (before clustering and speckle removal), back-projected on demand."""
        return PointCloud(points=self.points_of(self.above)[0], pixels=self.above, shape=self.shape)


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


def condition_depth(observation: Observation, noise: float, params: dict[str, float] | None = None, *,
                    in_place: bool = False) -> tuple[np.ndarray, dict[str, float]]:
    """The depth perception segments, and what each filter cost (seconds): what a sensor pipeline does.


    - *flying pixels* (always): a pixel lying between its two neighbours on a row or a column, more than
      ``flying_jump`` (relative to depth) from both, is a mixed return at a depth edge (the veil behind
      silhouettes) and becomes a hole. Exact renders have none, bar a few grazing-angle pixels.
    - *hole filling* (always; nothing to do on an exact render but the flying pixels): a hole pixel with a
      valid 8-neighbour takes the farthest such neighbour's depth, ``fill_passes`` times, so holes up to
      2 × ``fill_passes`` pixels across close (dark print on a box, a dropped edge pixel) and wider ones (an
      occlusion shadow) stay open. Farthest, not nearest or an average, so that filling never grows a
      foreground object over its background (librealsense's hole-filling filter, mode "farthest from around").
    - *smoothing* (only when the table's height noise exceeds ``smooth_above``, i.e. on a sensor's frame, never on
      an exact render), after the filling: a 3×3 median (holes count as far, so an edge never grows into a
      hole), then an edge-preserving bilateral filter (OpenCV, 5×5, range 3 mm: it averages within a surface,
      little across a crease, not across a depth edge; holes are ignored and kept). On the corpus scenes this
      set (against 5×5 median, range 1 cm, no median, 7×7) gave the best geometry under the Kinect model:
      stronger smoothing rounds the edges of small cubes into cylinders.

    `in_place`: filter ``observation.depth`` itself (a C-ordered, writeable float32 array the caller owns, as
    `segment`'s snapped depth) instead of a copy; any other depth is copied all the same.

    `segment` then raises the object height threshold to ``noise_heights`` times the table noise left after
    smoothing, and, on a noisy frame, drops the rim pixels of each candidate that are coloured like the table
    (`_drop_table_coloured_rim`, ``rim_passes`` times): depth edges jitter, the colour edges do not.
    """
    import cv2

    p = {**SEGMENTATION_PARAMS, **(params or {})}
    timings: dict[str, float] = {}
    started = time.perf_counter()
    depth = np.asarray(observation.depth, dtype=np.float32)
    if not (in_place and depth is observation.depth and depth.flags.c_contiguous and depth.flags.writeable):
        depth = np.array(depth, order="C")  # a copy, C-ordered (flat views): the filters write into it
    for at in _flying_indices(depth, p["flying_jump"]):
        depth.ravel()[at] = np.nan
    timings["flying_filter_s"] = time.perf_counter() - started
    started = time.perf_counter()
    todo = np.flatnonzero(~(depth > 0))  # holes: NaN (no return, flying) or not positive
    if todo.size and p["fill_passes"] > 0:
        # pass by pass, not one wide max filter: a hole takes its nearest ring's farthest depth, so a hole just
        # inside an object is filled from the object, not from the background a few pixels beyond its edge
        _fill_at(depth, todo, int(p["fill_passes"]))
    timings["hole_filling_s"] = time.perf_counter() - started
    if noise > p["smooth_above"]:
        started = time.perf_counter()
        holes = ~(depth > 0)
        if p["smooth_median"]:  # holes count as far: an edge next to a hole never grows into it
            depth = cv2.medianBlur(np.where(holes, np.float32(1e3), depth), int(p["smooth_median"]))
        if p["smooth_diameter"]:
            depth = cv2.bilateralFilter(np.where(holes, np.float32(0), depth), int(p["smooth_diameter"]),
                                        p["smooth_range"], p["smooth_space"])
        depth[holes] = np.nan
        timings["smoothing_s"] = time.perf_counter() - started
    return depth, timings


def _flying_pixels(depth: np.ndarray, jump: float) -> np.ndarray:
    """Pixels between their two row (or column) neighbours and more than ``jump · max(z, 0.5)`` from both, on a
    float32 depth image (`_flying_indices` as a mask)."""
    out = np.zeros(np.shape(depth), dtype=bool)
    for at in _flying_indices(np.ascontiguousarray(depth, dtype=np.float32), jump):
        out.ravel()[at] = True
    return out


#: `_flying_indices` takes the neighbour differences this many rows at a time.
_FLY_ROWS = 128


def _flying_indices(depth: np.ndarray, jump: float) -> list[np.ndarray]:
    """Flat indices of the flying pixels of the float32 `depth` (H×W, C-contiguous), on rows and on columns (a
    pixel can be in both).

    Per direction, the absolute neighbour differences are one array (``cv2.absdiff``, the float32 ``|a − b|`` in
    one pass; the step to the next pixel is the following pixel's step from the previous one), made
    `_FLY_ROWS` rows at a time into one scratch block (it stays in the cache), and the limit is at least
    ``jump · 0.5``: only pixels whose two steps both exceed that (depth edges, a few percent of the image) can
    be flying, and the exact test, the same float32 operations as on the whole image, runs on those alone.
    (NaN steps compare False, and the exact test is False on any NaN, so a pixel next to a hole is kept.)
    """
    import cv2

    floor = np.float32(jump) * np.float32(0.5)
    h, w = depth.shape
    flat = depth.ravel()
    found = []
    with np.errstate(invalid="ignore"):
        for gap in (1, w):
            if (w if gap == 1 else h) < 3:
                continue
            cands = []
            if gap == 1:
                step = np.empty((min(_FLY_ROWS, h), w - 1), np.float32)
                big = np.empty(step.shape, bool)
                for r in range(0, h, _FLY_ROWS):
                    e = min(r + _FLY_ROWS, h)
                    s, b = step[: e - r], big[: e - r]
                    s = cv2.absdiff(depth[r:e, 1:], depth[r:e, :-1], dst=s)
                    np.greater(s, floor, out=b)
                    f = np.flatnonzero(b[:, :-1] & b[:, 1:])
                    cands.append(f + 2 * (f // (w - 2)) + 1 + r * w)
            else:
                # steps between rows i and i + 1 for i in [r - 1, e) give the middle rows [r, e)
                step = np.empty((min(_FLY_ROWS, h) + 1, w), np.float32)
                big = np.empty(step.shape, bool)
                for r in range(1, h - 1, _FLY_ROWS):
                    e = min(r + _FLY_ROWS, h - 1)
                    s, b = step[: e - r + 1], big[: e - r + 1]
                    s = cv2.absdiff(depth[r:e + 1], depth[r - 1:e], dst=s)
                    np.greater(s, floor, out=b)
                    cands.append(np.flatnonzero(b[:-1] & b[1:]) + r * w)
            mid_at = np.concatenate(cands)
            prev, mid, nxt = flat[mid_at - gap], flat[mid_at], flat[mid_at + gap]
            lim = np.float32(jump) * np.maximum(mid, np.float32(0.5))
            da, db = mid - prev, nxt - mid
            found.append(mid_at[(np.abs(da) > lim) & (np.abs(db) > lim) & (da * db > 0)])
    return found


def _fill_holes(depth: np.ndarray, holes: np.ndarray, passes: int) -> None:
    """In place: each pass, every hole pixel with a valid 8-neighbour takes the farthest such neighbour's depth
    (what a 3×3 dilation of the depth with holes as 0 gives at the holes; pixels off the image are no
    neighbours), all pixels of a pass reading the depth before it. Sparse: the work is per hole pixel, and an
    exact render has a few dozen. `holes` loses the filled pixels."""
    holes.ravel()[_fill_at(depth, np.flatnonzero(holes), passes, ~holes.ravel())] = False


def _fill_at(depth: np.ndarray, todo: np.ndarray, passes: int, valid: np.ndarray | None = None) -> np.ndarray:
    """`_fill_holes` for the hole pixels `todo` (sorted flat indices); the flat indices filled. `valid` (flat,
    updated) tells the pixels that have a depth; None when they are exactly those with depth > 0 (the holes
    are all the others), which a filled pixel then is too, so no mask is kept."""
    h, w = depth.shape
    flat = depth.ravel()
    r0, c0 = np.divmod(todo, w)
    filled = []
    for _ in range(passes):
        if not todo.size:
            break
        farthest = np.zeros(todo.size, dtype=np.float32)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                if dr == 0 and dc == 0:
                    continue
                r, c = r0 + dr, c0 + dc
                inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
                at = np.where(inside, r * w + c, 0)
                there = flat[at]
                with np.errstate(invalid="ignore"):
                    has = valid[at] if valid is not None else there > 0
                value = np.where(inside & has, there, np.float32(0))
                farthest = np.maximum(farthest, value)
        take = farthest > 0
        flat[todo[take]] = farthest[take]
        if valid is not None:
            valid[todo[take]] = True
        filled.append(todo[take])
        todo, r0, c0 = todo[~take], r0[~take], c0[~take]
    return np.concatenate(filled) if filled else np.zeros(0, dtype=np.intp)


#: `_components` computes its links in blocks of about this many pixels, whole rows (the scratch stays in the
#: cache).
_LINK_BLOCK = 1 << 15


def _components(depth: np.ndarray, camera, pixels: np.ndarray, link: float,
                mask: np.ndarray | None = None) -> np.ndarray:
    """Connected-component label of each of `pixels` (sorted flat indices; −1 = none): 4-neighbours are linked
    when their 3-D points are within `link`.

    The link test is exact and works on the depth image itself, with no point grid: with z-depth ``z`` and the
    normalised image coordinates ``a = (u − cx)/fx``, ``b = (v − cy)/fy``, a pixel's camera point is
    ``z·(a, b, 1)``, so between right neighbours ``Δx = Δz·a + z₂/fx``, ``Δy = Δz·b``, ``Δz`` (and symmetrically
    for down neighbours); the distance is the same in every frame. Only the bounding box of the pixels is
    touched, in float32, as one flat run of pixels (a right neighbour is the next pixel, a down neighbour the
    pixel a box row on), in blocks of whole rows with the scratch in the cache; ``a``, ``b`` and ``a² + 1``,
    ``b² + 1`` per column and row are kept per camera (`_pixel_terms`) and broadcast over a block. Pixels with a cut link (a depth discontinuity)
    are set aside, the rest is labelled by ``cv2.connectedComponents`` with 4-connectivity (16-bit labels where
    they cannot overflow), and the set-aside pixels then take the label of a linked neighbour (a few passes). A pixel with no linked labelled neighbour stays unlabelled (−1): sensor speckle.
    Label numbers carry no meaning (`segment` orders candidates by their first pixel).
    """
    import cv2

    h, w = depth.shape
    r0 = int(pixels[0]) // w
    r1 = int(pixels[-1]) // w + 1
    rows = r1 - r0
    if mask is None:
        full = np.zeros(rows * w, dtype=bool)
        full[pixels - r0 * w] = True
        full = full.reshape(rows, w)
    else:
        full = mask.reshape(h, w)[r0:r1]
    used = np.flatnonzero(full.any(axis=0))
    c0, c1 = int(used[0]), int(used[-1]) + 1
    cols = c1 - c0
    n = rows * cols
    # the bounding box of the pixels, as one flat C-ordered run: a right neighbour is the next pixel (not across
    # a row end), a down neighbour the pixel `cols` on
    valid = np.ascontiguousarray(full[:, c0:c1]).reshape(-1)
    # the box's depth with one spare row, so that every block of whole rows has its right and down neighbours
    # (the pairs that leave the box are dropped below)
    z = np.zeros(n + cols, dtype=np.float32)
    z[:n].reshape(rows, cols)[:] = np.asarray(depth, dtype=np.float32)[r0:r1, c0:c1]
    a_col, aa1_col, b_row, bb1_row, inv_fx, inv_fy = _pixel_terms(camera, h, w)
    step = max(1, _LINK_BLOCK // cols)  # rows per block
    a, aa1 = np.tile(a_col[c0:c1], min(step, rows)), np.tile(aa1_col[c0:c1], min(step, rows))
    b, bb1 = b_row[r0:r1, None], bb1_row[r0:r1, None]
    limit = np.float32(link * link)
    right = np.empty(n, dtype=bool)
    down = np.empty(n, dtype=bool)
    t1, t2, t3 = (np.empty(min(step, rows) * cols, dtype=np.float32) for _ in range(3))
    with np.errstate(invalid="ignore", over="ignore"):
        for i in range(0, rows, step):
            j = min(i + step, rows)
            s, e, k = i * cols, j * cols, (j - i) * cols
            for gap, out in ((1, right), (cols, down)):
                z2 = z[s + gap:e + gap]
                dz = np.subtract(z2, z[s:e], out=t1[:k])
                if gap == 1:
                    d = np.multiply(dz, a[:k], out=t2[:k])
                    d += np.multiply(z2, inv_fx, out=t3[:k])
                else:
                    d = np.multiply(dz.reshape(j - i, cols), b[i:j], out=t2[:k].reshape(j - i, cols)).reshape(-1)
                    d += np.multiply(z2, inv_fy, out=t3[:k])
                d *= d
                dz *= dz
                if gap == 1:
                    dz.reshape(j - i, cols)[:] *= bb1[i:j]
                else:
                    dz *= aa1[:k]
                d += dz
                np.less(d, limit, out=out[s:e])
    right, down = right[:n - 1], down[:n - cols]
    both_r = valid[1:] & valid[:-1]
    both_r[cols - 1::cols] = False  # the last pixel of a row has no right neighbour
    both_d = valid[cols:] & valid[:-cols]
    right &= both_r
    down &= both_d
    broken = np.zeros(n, dtype=bool)
    cut = both_r > right
    broken[1:] = cut
    broken[:-1] |= cut
    cut = both_d > down
    broken[cols:] |= cut
    broken[:-cols] |= cut
    # 16-bit labels when they cannot overflow: a 4-connected image of N pixels has at most ⌈N/2⌉ components
    kind = cv2.CV_16U if n < 2 * np.iinfo(np.uint16).max else cv2.CV_32S
    _, lab = cv2.connectedComponents((valid > broken).view(np.uint8).reshape(rows, cols), connectivity=4,
                                     ltype=kind)
    lab = lab.reshape(-1)
    link_r = np.zeros(n, dtype=bool)
    link_r[:-1] = right
    link_d = np.zeros(n, dtype=bool)
    link_d[:-cols] = down
    lab = _attach(lab, np.flatnonzero(valid & broken), link_r, link_d, cols)
    out = lab[valid].astype(np.int32)  # the pixels in order: sorted, like the box in raster order
    out -= 1
    return out


def _attach(lab: np.ndarray, todo: np.ndarray, link_r: np.ndarray, link_d: np.ndarray, w: int,
            passes: int = 4) -> np.ndarray:
    """Give the set-aside pixels `todo` (flat indices into `lab`, a flat label image of width `w`, 0 = none) the
    label of a linked labelled neighbour, trying right, left, down, up in that order; a few synchronous passes,
    so a pixel two steps from a labelled one is reached on the second. Sparse: the work grows with the set-aside
    pixels (object boundaries), not with the image, and the four neighbours and links of each are looked up
    once, then read as one (pixels × 4) table per pass. `link_r[i]` links flat pixel i to i + 1 (False on the
    last column), `link_d[i]` links i to i + w (False on the last row).
    """
    size = lab.size
    todo = todo[lab[todo] == 0]
    if not todo.size:
        return lab
    neighbour = todo[:, None] + np.array([1, -1, w, -w])  # right, left, down, up
    linked = np.stack([link_r[todo], link_r[todo - 1] & (todo % w > 0), link_d[todo],
                       link_d[todo - w] & (todo >= w)], axis=1)
    np.clip(neighbour, 0, size - 1, out=neighbour)
    for _ in range(passes):
        value = lab[neighbour]
        take = linked & (value > 0)
        hit = take.any(axis=1)
        if not hit.any():
            break  # nothing changes any more
        rows = np.flatnonzero(hit)
        lab[todo[rows]] = value[rows, np.argmax(take[rows], axis=1)]  # the first linked labelled neighbour
        still = ~hit
        todo, neighbour, linked = todo[still], neighbour[still], linked[still]
        if not todo.size:
            break
    return lab


def _pixel_terms(camera, h: int, w: int) -> tuple:
    """float32 ``a = (u − cx)/fx`` and ``a² + 1`` per column, ``b = (v − cy)/fy`` and ``b² + 1`` per row (the values
    `_components` computes), ``1/fx``, ``1/fy``: kept per camera."""
    def make(centre: np.ndarray, rays: np.ndarray) -> tuple:
        k = np.asarray(camera.intrinsics, dtype=np.float64)
        fx, fy, cx, cy = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
        a = ((np.arange(w) - cx) / fx).astype(np.float32)
        b = ((np.arange(h) - cy) / fy).astype(np.float32)
        return a, a * a + 1, b, b * b + 1, np.float32(1.0 / fx), np.float32(1.0 / fy)
    return camera_constants(camera, "pixel_terms", make)


def _group(labels: np.ndarray, min_pixels: float) -> tuple[np.ndarray, np.ndarray]:
    """The components of at least `min_pixels` pixels: ``(spans, order)`` with ``order`` the positions (into
    `labels`) of their pixels, component after component by label, each in raster order (what a stable sort of
    the labels gives), and ``spans`` (K × 2) each component's [start, end) in ``order``.

    A component's pixels, in raster order, are its runs of equal consecutive labels in order: the runs (a few per
    row and object, not per pixel) are sorted stably by label and expanded, so no per-pixel sort.
    """
    n = len(labels)
    run_start = np.flatnonzero(labels[1:] != labels[:-1])
    run_start += 1
    run_start = np.concatenate((np.zeros(1, dtype=run_start.dtype), run_start))
    run_label = labels[run_start]
    run_len = np.diff(run_start, append=n)
    labelled = run_label >= 0
    if not labelled.any():
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int64)
    sizes = np.bincount(run_label[labelled], weights=run_len[labelled]).astype(np.int64)
    big = sizes >= min_pixels
    keep = labelled & big[np.where(labelled, run_label, 0)]
    run_start, run_label, run_len = run_start[keep], run_label[keep], run_len[keep]
    rank = np.argsort(run_label, kind="stable")
    run_start, run_len = run_start[rank], run_len[rank]
    placed = np.cumsum(run_len)
    order = np.repeat(run_start - (placed - run_len), run_len) + np.arange(int(placed[-1]) if len(placed) else 0)
    ends = np.cumsum(sizes[big])
    return np.stack([ends - sizes[big], ends], axis=1), order


def segment(observation: Observation, params: dict[str, float] | None = None) -> Segmentation:
    """The table and the object candidates of `observation` (see the module docstring).

    The plane is fitted on an evenly strided sample of the pixels; then every pixel's height above the plane
    comes from its depth and its camera ray (`_above_table`) without building the full point cloud, and only the
    pixels above the table are back-projected.
    """
    p = {**SEGMENTATION_PARAMS, **(params or {})}
    validate_observation(observation)
    # Depth snapped to DEPTH_UNIT (0.2 mm), the unit saved renders are written in: a frame read back from disk
    # is then segmented exactly like the render in memory (thresholds would otherwise flip borderline pixels).
    started = time.perf_counter()
    observation = replace(observation, depth=snap_depth(observation.depth))
    snap_s = time.perf_counter() - started
    depth = observation.depth
    h, w = depth.shape
    step = int(p["sample_stride"])
    table = _fit_table_sample(observation, step, p)
    depth, filter_timings = condition_depth(observation, table.noise, p, in_place=True)
    filter_timings = {"snap_s": snap_s, **filter_timings}
    observation = replace(observation, depth=depth)
    if "smoothing_s" in filter_timings:  # the height threshold follows the noise left after smoothing
        started = time.perf_counter()
        sample = back_project(observation, _sample_grid(observation.camera, step)[0])
        heights = table.to_table(sample.points)[:, 2]
        p["min_height"] = max(p["min_height"], p["noise_heights"] * _height_noise(heights, p))
        on_table = sample.pixels[np.abs(heights) < p["table_tolerance"]]
        table_rgb = np.median(np.asarray(observation.rgb).reshape(-1, 3)[on_table], axis=0)
        filter_timings["smoothing_s"] += time.perf_counter() - started
    idx, above_mask = _above_table_mask(observation, table, p)

    def points_of(pixels: np.ndarray, observation: Observation = observation) -> tuple[np.ndarray, np.ndarray]:
        points = points_at(observation, pixels)
        return points, table.to_table(points)

    lazy = bool(p["lazy_points"])
    points, local = (None, None) if lazy else points_of(idx)
    candidates: list[Candidate] = []
    if len(idx):
        labels = _components(depth, observation.camera, idx, p["link_distance"], above_mask)
        if "smoothing_s" in filter_timings and p["rim_passes"]:
            started = time.perf_counter()
            for _ in range(int(p["rim_passes"])):
                labels = _drop_table_coloured_rim(labels, idx, (h, w), observation.rgb, table_rgb)
            filter_timings["rim_colour_s"] = time.perf_counter() - started
        min_pixels = p["min_pixels"] if "smoothing_s" not in filter_timings else p["noisy_min_pixels"]
        spans, order = _group(labels, min_pixels)
        by_label = (idx[order], None, None) if lazy else (idx[order], points[order], local[order])
        # idx is sorted, so each span's first element is its component's first pixel in raster order (the
        # first pixels are distinct: any sort of them gives the same order)
        first = by_label[0][spans[:, 0]]
        spans = spans[np.argsort(first)].tolist()
        for k, (a, b) in enumerate(spans, start=1):
            if lazy:
                candidates.append(Candidate(f"c{k}", by_label[0][a:b], points_of=points_of))
            else:
                candidates.append(Candidate(f"c{k}", by_label[0][a:b], by_label[1][a:b], by_label[2][a:b]))
    return Segmentation(table=table, candidates=candidates, above=idx, shape=(h, w), points_of=points_of,
                        filter_timings=filter_timings, depth=depth)


def _drop_table_coloured_rim(labels: np.ndarray, idx: np.ndarray, shape: tuple[int, int], rgb: np.ndarray,
                             table_rgb: np.ndarray) -> np.ndarray:
    """`labels` without the rim pixels (a 4-neighbour outside the component) whose colour is nearer the table's
    than the mean colour of their component's inner pixels: background that took an object's depth."""
    h, w = shape
    r0, r1 = int(idx[0]) // w, int(idx[-1]) // w + 1
    image = np.full((r1 - r0) * w, -1, dtype=np.int32)
    local = idx - r0 * w
    image[local] = labels
    image = image.reshape(r1 - r0, w)
    edge = np.zeros(image.shape, dtype=bool)
    edge[:, 1:] |= image[:, 1:] != image[:, :-1]
    edge[:, :-1] |= image[:, 1:] != image[:, :-1]
    edge[1:] |= image[1:] != image[:-1]
    edge[:-1] |= image[1:] != image[:-1]
    rim = edge.ravel()[local] & (labels >= 0)
    colour = np.asarray(rgb, dtype=np.float32).reshape(-1, 3)[idx]
    inner = ~rim & (labels >= 0)
    n = int(labels.max()) + 1 if len(labels) and labels.max() >= 0 else 0
    count = np.bincount(labels[inner], minlength=n).astype(np.float32)
    mean = np.stack([np.bincount(labels[inner], weights=colour[inner, c], minlength=n) for c in range(3)], 1)
    mean /= np.maximum(count, 1)[:, None]
    at = np.flatnonzero(rim)
    own = mean[labels[at]]
    d_own = np.sum((colour[at] - own) ** 2, axis=1)
    d_table = np.sum((colour[at] - np.asarray(table_rgb, dtype=np.float32)) ** 2, axis=1)
    out = labels.copy()
    out[at[(d_table < d_own) & (count[labels[at]] > 0)]] = -1
    return out


#: `_above_table` works through the image in blocks of this many pixels (its scratch stays in the cache).
_ABOVE_BLOCK = 1 << 16


def _ray_components(camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The camera's rays as three contiguous float32 columns (x, y, z), kept per camera."""
    return camera_constants(camera, "ray_components",
                            lambda centre, rays: tuple(np.ascontiguousarray(rays[:, i], dtype=np.float32)
                                                       for i in range(3)))


def _above_table(observation: Observation, table: TablePlane, p: dict[str, float]) -> np.ndarray:
    """Flat indices (sorted) of the pixels above the table (`_above_table_mask`)."""
    return _above_table_mask(observation, table, p)[0]


def _above_table_mask(observation: Observation, table: TablePlane,
                      p: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices (sorted) of the pixels whose point lies above the table: between ``min_height`` and
    ``max_height`` over the plane and inside the table's extent (± ``extent_margin``).

    A pixel's table-frame coordinates are ``R · (centre − origin) + depth · (R · ray)``: affine in its depth,
    with slopes from the camera's rays (kept per camera as three contiguous float32 columns). The height test
    runs on the whole image in a few float32 array operations, block by block (the same operations, with
    their scratch in the cache), the extent test only on the pixels that pass it; no point cloud is built for
    either. Also the same pixels as an H×W mask.
    """
    comps = _ray_components(observation.camera)
    centre, _ = camera_rays(observation.camera)
    rot = table.rotation
    base = rot @ (centre - table.origin)
    depth = np.asarray(observation.depth, dtype=np.float32).ravel()
    n = depth.size
    r0, r1, r2 = (np.float32(v) for v in rot[2])
    b2 = np.float32(base[2])
    lo, hi = p["min_height"], p["max_height"]
    mask = np.empty(n, dtype=bool)
    size = min(_ABOVE_BLOCK, n)
    slope, term, upper = np.empty(size, np.float32), np.empty(size, np.float32), np.empty(size, bool)
    with np.errstate(invalid="ignore"):  # NaN depth (no return) compares False
        for start in range(0, n, _ABOVE_BLOCK):
            stop = min(start + _ABOVE_BLOCK, n)
            k = stop - start
            s, t, u = slope[:k], term[:k], upper[:k]
            np.multiply(comps[0][start:stop], r0, out=s)
            s += np.multiply(comps[1][start:stop], r1, out=t)
            s += np.multiply(comps[2][start:stop], r2, out=t)
            s *= depth[start:stop]
            s += b2
            m = mask[start:stop]
            np.greater(s, lo, out=m)
            m &= np.less(s, hi, out=u)
    idx = np.flatnonzero(mask)
    d = depth[idx]
    rays_at = [c[idx] for c in comps]
    keep = np.ones(len(idx), dtype=bool)
    m = p["extent_margin"]
    for axis, (lo, hi) in ((0, table.x_range), (1, table.y_range)):
        coord = rays_at[0] * np.float32(rot[axis, 0])
        coord += rays_at[1] * np.float32(rot[axis, 1])
        coord += rays_at[2] * np.float32(rot[axis, 2])
        coord *= d
        coord += np.float32(base[axis])
        keep &= (coord > lo - m) & (coord < hi + m)
    mask[idx[~keep]] = False
    return idx[keep], mask.reshape(np.shape(observation.depth))
