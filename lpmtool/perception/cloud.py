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
    if not _any_valid_depth(depth):
        raise BadInput(f"observation {observation.scene_id!r}: the depth image has no valid (finite, positive) "
                       "value")


def _any_valid_depth(depth: np.ndarray) -> bool:
    """Whether some depth is finite and positive: ``(isfinite(depth) & (depth > 0)).any()``, trying an evenly
    strided sample of 64 pixels first (on a real frame one of them is valid) before the whole image."""
    if depth.dtype.kind != "f":
        return bool((np.isfinite(depth) & (depth > 0)).any())
    flat = depth.reshape(-1)
    with np.errstate(invalid="ignore"):  # NaN compares False
        for probe in (flat[:: max(1, flat.size // 64)], flat):
            if np.any((probe > 0) & (probe < np.inf)):
                return True
    return False


_RAYS: dict[tuple, tuple[np.ndarray, np.ndarray, dict]] = {}


def _camera_entry(camera) -> tuple[np.ndarray, np.ndarray, dict]:
    """(centre, rays, derived constants) of `camera`, computed once per calibration; at most 4 cameras are kept
    (the oldest is dropped)."""
    k = np.asarray(camera.intrinsics, dtype=np.float64)
    ext = np.asarray(camera.extrinsics, dtype=np.float64)
    key = (camera.width, camera.height, k.tobytes(), ext.tobytes())
    hit = _RAYS.get(key)
    if hit is not None:
        return hit
    v, u = np.divmod(np.arange(camera.width * camera.height), camera.width)
    cam = np.stack([(u - k[0, 2]) / k[0, 0], (v - k[1, 2]) / k[1, 1], np.ones(len(u))], axis=1)
    rot, trans = ext[:3, :3], ext[:3, 3]
    rays = np.ascontiguousarray(cam @ rot)  # R^T d, row-vector form
    centre = -rot.T @ trans
    if len(_RAYS) >= 4:
        _RAYS.pop(next(iter(_RAYS)))
    _RAYS[key] = (centre, rays, {})
    return _RAYS[key]


def camera_rays(camera) -> tuple[np.ndarray, np.ndarray]:
    """(camera centre (3,), rays (H·W, 3)) in the world frame, with ``point = centre + depth · ray``.

    A ray is the world direction of a pixel scaled so that its camera-z component is 1 (depth is z-depth). The
    rays depend only on the camera's calibration, so they are computed once per camera and reused.
    """
    centre, rays, _ = _camera_entry(camera)
    return centre, rays


def camera_constants(camera, name: str, make):
    """A constant derived from `camera`'s calibration (and its rays), computed once per camera by
    ``make(centre, rays)`` and kept beside its rays under `name` (so it goes when the camera's rays go)."""
    centre, rays, derived = _camera_entry(camera)
    hit = derived.get(name)
    if hit is None:
        hit = derived[name] = make(centre, rays)
    return hit


def valid_pixels(observation: Observation) -> np.ndarray:
    """Flat indices of the pixels with a usable depth (finite, positive, nearer than the far plane)."""
    flat = np.asarray(observation.depth).ravel()
    with np.errstate(invalid="ignore"):
        ok = (flat > 0) & (flat < observation.camera.far * 0.999)  # NaN compares False
    return np.flatnonzero(ok)


def points_at(observation: Observation, pixels: np.ndarray) -> np.ndarray:
    """World-frame points (N, 3) of the given flat pixel indices (which must have a valid depth)."""
    centre, rays = camera_rays(observation.camera)
    z = np.asarray(observation.depth).ravel()[pixels].astype(np.float64)
    return centre + z[:, None] * rays[pixels]


def back_project(observation: Observation, pixels: np.ndarray | None = None) -> PointCloud:
    """The world-frame point cloud of `observation` (or of the given pixels); invalid depths are dropped.

    Pixel ``(row v, col u)`` with depth ``z`` maps to camera point ``((u - cx) z / fx, (v - cy) z / fy, z)`` and
    then to the world through the inverse of ``extrinsics`` (world→camera).
    """
    validate_observation(observation)
    h, w = np.asarray(observation.depth).shape
    if pixels is None:
        pixels = valid_pixels(observation)
    else:
        pixels = np.asarray(pixels, dtype=np.int64)
        d = np.asarray(observation.depth).ravel()[pixels]
        with np.errstate(invalid="ignore"):
            pixels = pixels[(d > 0) & (d < observation.camera.far * 0.999)]
    return PointCloud(points=points_at(observation, pixels), pixels=pixels.astype(np.int64), shape=(h, w))
