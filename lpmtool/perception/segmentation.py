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

from lpmtool.observation import Observation, snap_depth
from lpmtool.perception.cloud import (
    PointCloud,
    back_project,
    camera_constants,
    camera_rays,
    points_at,
    validate_observation,
)
from lpmtool.perception.clustering import _components, _drop_table_coloured_rim, _group
from lpmtool.perception.depth_conditioning import condition_depth
from lpmtool.perception.occlusion import OCCLUSION_PARAMS, join_parts
from lpmtool.perception.segmentation_params import SEGMENTATION_PARAMS
from lpmtool.perception.separation import SEPARATION_PARAMS, separate
from lpmtool.perception.table import (
    TablePlane,
    _fit_table_sample,
    _height_noise,
    _sample_grid,
    fit_table,
    ransac_plane,
)

__all__ = ["SEGMENTATION_PARAMS", "Candidate", "Segmentation", "TablePlane", "condition_depth", "fit_table",
           "ransac_plane", "segment"]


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
        if p["separate"]:
            started = time.perf_counter()
            sep = {k: v for k, v in (params or {}).items() if k in SEPARATION_PARAMS}
            if "smoothing_s" in filter_timings:  # a sensor's frame: noise scatters boundary pixels over single
                sep.update(seal=0, jump=1.0)     # objects (growing them closes cuts) and fakes 2 mm depth steps
            labels = separate(labels, idx, (h, w), depth, observation.rgb, observation.camera, sep)
            filter_timings["separation_s"] = time.perf_counter() - started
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
    if (p["join_fragments"] or p["join_occluded"]) and len(candidates) > 1:
        started = time.perf_counter()
        groups = join_parts(candidates, (h, w), observation.rgb, depth,
                            {k: v for k, v in (params or {}).items() if k in OCCLUSION_PARAMS},
                            fragments=bool(p["join_fragments"]), occluded=bool(p["join_occluded"]))
        if groups is not None:
            candidates = [Candidate(f"c{k}", px, points_of=points_of) for k, px in enumerate(groups, start=1)]
        filter_timings["occlusion_s"] = time.perf_counter() - started
    return Segmentation(table=table, candidates=candidates, above=idx, shape=(h, w), points_of=points_of,
                        filter_timings=filter_timings, depth=depth)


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
