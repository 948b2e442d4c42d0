"""The observation seam: what the world (PyBullet) hands to perception. Plain, typed data.

Frames (documented in docs/WORLD.md and tested):
- World/robot frame: origin at the centre of the table top, ``+x`` away from the robot (far edge), ``+y`` to the
  robot's left, ``+z`` up. The table top is the plane ``z = 0``.
- Camera frame (OpenCV): ``+x`` image right, ``+y`` image down, ``+z`` forward. The head-mounted camera looks
  from the robot's side over the table, so image right is the robot's right (``-y``) and the image bottom is
  near the robot (small ``x``).
- `Camera.extrinsics` is the 4×4 world→camera transform; `Camera.intrinsics` the 3×3 pinhole matrix K.
- `Observation.depth` is metric z-depth along the camera axis in metres (float32); NaN where there is no return.

Perception reads only `Observation`. Ground truth (instance mask, object table) is a separate type in
`lpmtool.world` that only evaluators and the gold annotator read.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Perception's depth resolution (m): TUM RGB-D's unit (5000 per metre), finer than any consumer sensor's. Depth is
#: snapped to it before segmentation (`snap_depth`) and saved renders are written in it, so a frame read back
#: from disk is perceived exactly like the render in memory.
DEPTH_UNIT = 0.0002


#: `snap_depth` works through the image in blocks of this many pixels (its float64 scratch stays in the cache).
_SNAP_BLOCK = 1 << 16


def snap_depth(depth: np.ndarray, unit: float = DEPTH_UNIT) -> np.ndarray:
    """`depth` (m, NaN = none) rounded to whole `unit`s, float32, computed as a 16-bit PNG reader does (NaN kept).

    Idempotent, and equal bit for bit to ``uint16_units * float32(unit)`` for the units ``rint(depth / unit)``
    (in float64). For float32 depth and the default unit the quotient is taken as ``depth * (1 / unit)``, a
    product instead of a division: the result is the same for every one of the 2³² float32 values (checked
    exhaustively: both give the same float32 bits, NaN for NaN).
    """
    depth = np.asarray(depth)
    out = np.empty(depth.shape, dtype=np.float32)
    src, dst = depth.reshape(-1), out.reshape(-1)
    product = unit == DEPTH_UNIT and depth.dtype == np.float32
    scratch = np.empty(min(_SNAP_BLOCK, src.size), dtype=np.float64)
    step = np.float32(unit)
    with np.errstate(invalid="ignore"):
        for start in range(0, src.size, _SNAP_BLOCK):
            stop = min(start + _SNAP_BLOCK, src.size)
            units = scratch[: stop - start]
            if product:
                np.multiply(src[start:stop], 1.0 / DEPTH_UNIT, out=units, dtype=np.float64)
            else:
                np.divide(src[start:stop], unit, out=units, dtype=np.float64)
            np.rint(units, out=units)
            # the units to float32 (exact below 2^24), times float32(unit) in float32
            np.multiply(units, step, out=dst[start:stop], dtype=np.float32, casting="unsafe")
    return out


@dataclass(frozen=True)
class Camera:
    width: int
    height: int
    intrinsics: np.ndarray  # (3, 3) float64, K
    extrinsics: np.ndarray  # (4, 4) float64, world -> camera (OpenCV axes)
    near: float = 0.05
    far: float = 5.0

    @property
    def camera_to_world(self) -> np.ndarray:
        return np.linalg.inv(self.extrinsics)

    @property
    def position(self) -> np.ndarray:
        return self.camera_to_world[:3, 3]


@dataclass(frozen=True)
class Observation:
    """One RGB-D frame with its camera."""

    scene_id: str
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 metres, NaN = no return
    camera: Camera
