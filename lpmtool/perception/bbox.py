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


def axis_aligned_box(local_points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(min corner, max corner) of the points, bottom on the table plane."""
    lo = local_points.min(axis=0)
    hi = local_points.max(axis=0)
    lo = np.array([lo[0], lo[1], 0.0])
    return lo, hi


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
    """``bd:non_oriented``: property ``aabb`` = (min, max)."""

    def __call__(self, local_point_sets) -> list[dict]:
        return [{"aabb": axis_aligned_box(p)} for p in local_point_sets]


class OrientedBoxDetector:
    """``bd:oriented``: property ``obb`` = (center, extent, rotation)."""

    def __call__(self, boxes: list[OrientedBox]) -> list[dict]:
        return [{"obb": (b.center, b.extent, b.rotation)} for b in boxes]
