"""Depth-noise models for simulator renders: what a Kinect-like or RealSense-like sensor would have returned.

A clean TinyRenderer depth is exact, sharp and complete. `apply_noise(observation, model, seed)` degrades it the
way a consumer RGB-D sensor does, in this order (each step on the depth of the previous one; RGB is unchanged):

1. *Lateral jitter at edges.* Within 2 px of a depth discontinuity each pixel takes the depth of a pixel
   displaced by a Gaussian offset of σ_L pixels (rounded), so silhouettes become ragged and depth and colour
   disagree by a pixel or two there.
2. *Flying pixels.* A fraction of the far-side pixels at a discontinuity take a depth between the two sides
   (mixed returns), the veil that hangs behind object edges in real frames.
3. *Axial noise.* Gaussian, σ_z growing with distance (formulas below), independent per pixel.
4. *Missing pixels.* (a) the occlusion shadow: left of a foreground edge the background is invisible to the
   projector (Kinect) or the second imager (stereo), a band of width f·b·(1/z_near − 1/z_far) pixels for
   baseline b; (b) random dropout of the pixels on a discontinuity; (c) dark surfaces (max RGB channel below
   `dark_value`) and specular highlights (every channel ≥ 250) lose their return with a probability.
5. *Quantization* to 1 mm, as the drivers deliver depth (uint16 millimetres).

Models (`NOISE_MODELS`):

- ``kinect``: axial σ_z(z) = 1.2 mm + 1.9 mm·(z − 0.4 m)², lateral σ_L = 0.8 px: C. V. Nguyen, S. Izadi and
  D. Lovell, "Modeling Kinect Sensor Noise for Improved 3D Reconstruction and Tracking", 3DIMPVT 2012 (their
  fits for surface angles below about 60°; the angle-dependent terms are left out). Baseline 7.5 cm
  (projector to IR camera).
- ``realsense``: a D435 at 848×480: axial RMS error σ_z = z²·s / (f·b) with subpixel s = 0.08, f = 424 /
  tan(87°/2) ≈ 447 px, b = 50 mm, i.e. 3.6 mm at 1 m (Intel, "Tuning depth cameras for best performance",
  Grunnet-Jepsen et al., RealSense white paper; the quadratic growth with distance is what Ahn et al., "Analysis
  and Noise Modeling of the Intel RealSense D435 for Mobile Robots", URAI 2019, measured). σ_L = 1 px and the
  dropout rates are assumptions of this model, not measured values.

The edge, flying-pixel, dark and specular rates of both models are plausible choices for a table-top scene, not
fitted to a sensor. The draw is seeded: the same observation, model and seed give the same depth bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from lpmtool.errors import BadInput
from lpmtool.observation import Observation

NOISE_CHOICES = ("none", "kinect", "realsense")
QUANTUM = 0.001  # m: drivers deliver uint16 millimetres
MAX_SHADOW_PX = 12


@dataclass(frozen=True)
class SensorNoise:
    """One sensor's noise parameters (see the module docstring for the sources)."""

    name: str
    axial: str  # "kinect": a + b (z - z0)²;  "stereo": z² s / (f b)
    a: float = 0.0
    b: float = 0.0
    z0: float = 0.0
    subpixel: float = 0.0
    focal_px: float = 0.0
    baseline: float = 0.075  # m, for the occlusion shadow (and the stereo formula)
    lateral_px: float = 0.8
    jump: float = 0.01  # m (at 1 m; scales with z): a neighbour step bigger than this is a discontinuity
    edge_dropout: float = 0.25
    flying: float = 0.1
    dark_value: int = 30
    dark_dropout: float = 0.5
    specular_dropout: float = 0.5

    def sigma_z(self, z: np.ndarray) -> np.ndarray:
        """Axial standard deviation (m) at depth `z` (m)."""
        if self.axial == "kinect":
            return self.a + self.b * (z - self.z0) ** 2
        return z * z * self.subpixel / (self.focal_px * self.baseline)


NOISE_MODELS: dict[str, SensorNoise] = {
    "kinect": SensorNoise(name="kinect", axial="kinect", a=0.0012, b=0.0019, z0=0.4, baseline=0.075,
                          lateral_px=0.8, edge_dropout=0.25, flying=0.1),
    "realsense": SensorNoise(name="realsense", axial="stereo", subpixel=0.08,
                             focal_px=424.0 / math.tan(math.radians(87.0 / 2)), baseline=0.050,
                             lateral_px=1.0, edge_dropout=0.3, flying=0.2),
}


def check_noise_model(name: str) -> None:
    """`BadInput` unless `name` is one of `NOISE_CHOICES`."""
    if name not in NOISE_CHOICES:
        from lpmtool.errors import did_you_mean

        raise BadInput(f"unknown noise model {name!r}{did_you_mean(name, NOISE_CHOICES)} "
                       f"(choose {'|'.join(NOISE_CHOICES)})")


def _discontinuities(z: np.ndarray, jump: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(right steps, down steps, pixels on a step): |Δz| between 4-neighbours above ``jump · max(z, 0.5)``."""
    with np.errstate(invalid="ignore"):
        zr = np.fmax(z[:, 1:], z[:, :-1])
        right = np.abs(z[:, 1:] - z[:, :-1]) > jump * np.maximum(zr, 0.5)
        zd = np.fmax(z[1:], z[:-1])
        down = np.abs(z[1:] - z[:-1]) > jump * np.maximum(zd, 0.5)
    on = np.zeros(z.shape, dtype=bool)
    on[:, 1:] |= right
    on[:, :-1] |= right
    on[1:] |= down
    on[:-1] |= down
    return right, down, on


def noisy_depth(depth: np.ndarray, rgb: np.ndarray, fx: float, model: SensorNoise,
                rng: np.random.Generator) -> np.ndarray:
    """The depth (float32 m, NaN = no return) that `model` would return for the exact `depth`."""
    import cv2

    z = np.asarray(depth, dtype=np.float64)
    h, w = z.shape
    _, _, edge = _discontinuities(z, model.jump)
    # 1. lateral jitter near edges: resample from a displaced pixel
    band = cv2.dilate(edge.view(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    rows, cols = np.nonzero(band)
    dv = np.clip(np.rint(rng.normal(0.0, model.lateral_px, len(rows))), -3, 3).astype(np.int64)
    du = np.clip(np.rint(rng.normal(0.0, model.lateral_px, len(rows))), -3, 3).astype(np.int64)
    out = z.copy()
    out[rows, cols] = z[np.clip(rows + dv, 0, h - 1), np.clip(cols + du, 0, w - 1)]
    z = out
    right, _, edge = _discontinuities(z, model.jump)
    # 2. flying pixels: far-side edge pixels take a depth between their side and the nearest neighbour's
    finite = np.where(np.isfinite(z), z, np.inf).astype(np.float32)
    nearest = cv2.erode(finite, np.ones((3, 3), np.uint8)).astype(np.float64)
    with np.errstate(invalid="ignore"):
        far_side = edge & np.isfinite(z) & (z - nearest > model.jump * np.maximum(z, 0.5))
    fly = far_side & (rng.random(z.shape) < model.flying)
    alpha = rng.uniform(0.2, 0.8, int(fly.sum()))
    z[fly] = nearest[fly] + alpha * (z[fly] - nearest[fly])
    # 3. axial noise
    with np.errstate(invalid="ignore"):
        z = z + rng.standard_normal(z.shape) * model.sigma_z(np.nan_to_num(z, nan=1.0))
    # 4a. occlusion shadow left of foreground edges: a step where the left pixel is farther
    drop = np.zeros(z.shape, dtype=bool)
    zl, zr = z[:, :-1], z[:, 1:]
    with np.errstate(invalid="ignore", divide="ignore"):
        step = right & (zl > zr)
        width = np.where(step, np.ceil(fx * model.baseline * (1.0 / zr - 1.0 / zl)), 0)
    width = np.clip(np.nan_to_num(width), 0, MAX_SHADOW_PX).astype(np.int64)
    for k in range(int(width.max(initial=0))):
        # pixel u - k (u = the farther pixel of the step, column index of zl) is in a shadow of width > k
        drop[:, : w - 1 - k] |= width[:, k:] > k
    # 4b. dropout on discontinuities, 4c. dark and specular surfaces
    drop |= edge & (rng.random(z.shape) < model.edge_dropout)
    value = np.asarray(rgb)[:, :, :3].max(axis=2)
    dark = value < model.dark_value
    specular = np.asarray(rgb)[:, :, :3].min(axis=2) >= 250
    draw = rng.random(z.shape)
    drop |= (dark & (draw < model.dark_dropout)) | (specular & (draw < model.specular_dropout))
    # 5. quantization
    with np.errstate(invalid="ignore"):
        z = np.rint(z / QUANTUM) * QUANTUM
        z[drop | ~(z > 0)] = np.nan
    return z.astype(np.float32)


def apply_noise(observation: Observation, model: str, seed: int = 0) -> Observation:
    """`observation` with its depth as `model` (``none``, ``kinect``, ``realsense``) would return it; seeded."""
    check_noise_model(model)
    if model == "none":
        return observation
    params = NOISE_MODELS[model]
    rng = np.random.default_rng([int(seed), NOISE_CHOICES.index(model)])
    fx = float(np.asarray(observation.camera.intrinsics)[0, 0])
    depth = noisy_depth(observation.depth, observation.rgb, fx, params, rng)
    return replace(observation, depth=depth)
