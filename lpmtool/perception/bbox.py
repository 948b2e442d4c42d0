"""Bounding-box elements ``bd:*``: axis-aligned (``bd:non_oriented``) and PCA-oriented (``bd:oriented``) boxes.

Boxes are in the table frame (z up from the fitted plane). An object rests on the table and the table hides
its underside, so every box extends down to the plane (z = 0) instead of stopping at the lowest visible point.
The oriented box keeps its vertical axis upright (settled objects stand on a face) and takes its yaw from the
principal axis of the points' footprint (PCA of x, y); when the footprint is near-square PCA's axes are
arbitrary, so the minimum-area rectangle (rotating calipers, OpenCV) is taken when it is tighter.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

#: at most about this many points fix the oriented box's axes
OUTLINE_POINTS = 600


@dataclass(frozen=True)
class OrientedBox:
    center: np.ndarray  # (3,)
    extent: np.ndarray  # (3,) full side lengths along the box axes
    rotation: np.ndarray  # (3, 3) box axes as columns (box -> table frame)

    @property
    def yaw(self) -> float:
        return float(np.arctan2(self.rotation[1, 0], self.rotation[0, 0]))


Extent = tuple[np.ndarray, np.ndarray]


def point_extent(local_points: np.ndarray) -> Extent:
    """(min, max) of the points per table axis. Reduced column by column: NumPy's ``min(axis=0)`` over an
    (N, 3) array is about twice as slow. The region, 3-DOF pose and axis-aligned box elements share it."""
    cols = local_points.T
    return (np.array([cols[0].min(), cols[1].min(), cols[2].min()]),
            np.array([cols[0].max(), cols[1].max(), cols[2].max()]))


def axis_aligned_box(local_points: np.ndarray, extent: Extent | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(min corner, max corner) of the points, bottom on the table plane."""
    lo, hi = extent if extent is not None else point_extent(local_points)
    return np.array([lo[0], lo[1], 0.0]), hi.copy()


def oriented_box(local_points: np.ndarray) -> OrientedBox:
    """Upright PCA box: yaw from the footprint's principal axis, extents from the points along the axes."""
    xy = local_points[:, :2]
    # the axes come from an evenly strided sample (points are in raster order, so it covers the footprint);
    # the extents below use every point
    sample = xy[:: max(1, len(xy) // OUTLINE_POINTS)]
    mean = sample.mean(axis=0)
    cov = np.cov((sample - mean).T) if len(sample) > 2 else np.eye(2)
    _, vecs = np.linalg.eigh(cov)
    major = vecs[:, 1]
    if major[0] < 0 or (major[0] == 0 and major[1] < 0):  # canonical sign: yaw in (-90°, 90°]
        major = -major
    minor = np.array([-major[1], major[0]])
    u, v = xy @ major, xy @ minor
    # PCA's axes are arbitrary for a square footprint (a cube): then the minimum-area rectangle's edges win
    (_, _), (w, h), ang = cv2.minAreaRect(sample.astype(np.float32))
    if w * h < 0.97 * np.ptp(u) * np.ptp(v):
        t = np.radians(ang) + (0.0 if w >= h else np.pi / 2)
        major = np.array([np.cos(t), np.sin(t)])
        if major[0] < 0 or (major[0] == 0 and major[1] < 0):
            major = -major
        minor = np.array([-major[1], major[0]])
        u, v = xy @ major, xy @ minor
    zmax = float(local_points[:, 2].max())
    lo = np.array([u.min(), v.min(), 0.0])
    hi = np.array([u.max(), v.max(), zmax])
    mid = 0.5 * (lo + hi)
    rotation = np.array([[major[0], minor[0], 0.0], [major[1], minor[1], 0.0], [0.0, 0.0, 1.0]])
    center = np.array([mid[0] * major[0] + mid[1] * minor[0], mid[0] * major[1] + mid[1] * minor[1], mid[2]])
    return OrientedBox(center=center, extent=hi - lo, rotation=rotation)


class AxisAlignedBoxDetector:
    """``bd:non_oriented``: property ``aabb`` = (min, max). `extents`: each set's `point_extent`, when known."""

    def __call__(self, local_point_sets, extents: list[Extent] | None = None) -> list[dict]:
        extents = extents or [None] * len(local_point_sets)
        return [{"aabb": axis_aligned_box(p, e)} for p, e in zip(local_point_sets, extents, strict=True)]


class OrientedBoxDetector:
    """``bd:oriented``: property ``obb`` = (center, extent, rotation)."""

    def __call__(self, boxes: list[OrientedBox]) -> list[dict]:
        return [{"obb": (b.center, b.extent, b.rotation)} for b in boxes]
