"""Back-projection of a depth image into a world-frame point cloud that remembers its pixels.

Every point keeps the flat index (``row * width + col``) of the pixel it came from, so later stages can go back
from 3-D clusters to image crops (labels, colours) without a second projection. The cloud is computed once per
observation, fully vectorised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lpmtool.errors import BadInput
from lpmtool.observation import Observation


@dataclass(frozen=True)
class PointCloud:
    """World-frame points of one observation.

    Attributes
    ----------
    points : (N, 3) float64, world frame (metres).
    pixels : (N,) int64, flat pixel index of each point into the ``H×W`` image.
    shape : (H, W) of the image the points came from.
    """

    points: np.ndarray
    pixels: np.ndarray
    shape: tuple[int, int]

    def __len__(self) -> int:
        return len(self.pixels)


def validate_observation(observation: Observation) -> None:
    """`BadInput` when the observation cannot be perceived (shapes disagree, depth empty or all NaN)."""
    depth, rgb, cam = observation.depth, observation.rgb, observation.camera
    if depth is None or np.asarray(depth).size == 0:
        raise BadInput(f"observation {observation.scene_id!r}: the depth image is empty")
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise BadInput(f"observation {observation.scene_id!r}: depth must be H×W, got shape {depth.shape}")
    if depth.shape != (cam.height, cam.width):
        raise BadInput(f"observation {observation.scene_id!r}: depth is {depth.shape[1]}×{depth.shape[0]} but "
                       f"the camera is {cam.width}×{cam.height}")
    rgb = np.asarray(rgb)
    if rgb.shape[:2] != depth.shape or rgb.ndim != 3 or rgb.shape[2] < 3:
        raise BadInput(f"observation {observation.scene_id!r}: rgb shape {rgb.shape} does not match depth "
                       f"{depth.shape}")
    if np.asarray(cam.intrinsics).shape != (3, 3) or np.asarray(cam.extrinsics).shape != (4, 4):
        raise BadInput(f"observation {observation.scene_id!r}: intrinsics must be 3×3 and extrinsics 4×4")
    finite = np.isfinite(depth) & (depth > 0)
    if not finite.any():
        raise BadInput(f"observation {observation.scene_id!r}: the depth image has no valid (finite, positive) "
                       "value")


def back_project(observation: Observation, max_depth: float | None = None) -> PointCloud:
    """The world-frame point cloud of `observation`; NaN, non-positive and beyond-far depths are dropped.

    Pixel ``(row v, col u)`` with depth ``z`` maps to camera point ``((u - cx) z / fx, (v - cy) z / fy, z)`` and
    then to the world through the inverse of ``extrinsics`` (world→camera).
    """
    validate_observation(observation)
    cam = observation.camera
    depth = np.asarray(observation.depth, dtype=np.float64)
    h, w = depth.shape
    limit = cam.far if max_depth is None else min(max_depth, cam.far)
    flat = depth.ravel()
    valid = np.isfinite(flat) & (flat > 0) & (flat < limit * 0.999)
    pixels = np.flatnonzero(valid)
    z = flat[pixels]
    v, u = np.divmod(pixels, w)
    k = np.asarray(cam.intrinsics, dtype=np.float64)
    x = (u - k[0, 2]) * z / k[0, 0]
    y = (v - k[1, 2]) * z / k[1, 1]
    cam_points = np.stack([x, y, z], axis=1)
    ext = np.asarray(cam.extrinsics, dtype=np.float64)
    rot, trans = ext[:3, :3], ext[:3, 3]
    world = (cam_points - trans) @ rot  # R^T (p - t), row-vector form
    return PointCloud(points=world, pixels=pixels.astype(np.int64), shape=(h, w))
