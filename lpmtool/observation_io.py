"""RGB-D observations on disk: the folder format that real sensors and ``lpmtool scenes render --save`` share.

A folder holds three files:

- ``rgb.png``: 8-bit colour (3 channels; a 4th, alpha, is ignored);
- ``depth.png``: 16-bit single channel, z-depth along the optical axis in units of ``depth_scale`` metres,
  0 = no return. This is how RealSense (``depth_scale`` 0.001, millimetres) and TUM RGB-D (5000 units per metre,
  ``depth_scale`` 0.0002) write depth;
- ``camera.json``: ``width``, ``height``, ``fx``, ``fy``, ``cx``, ``cy`` (pixels), ``depth_scale`` (metres per
  unit) and, when known, ``camera_to_robot``: the 4×4 transform (row-major nested lists) from the camera's
  optical frame (OpenCV axes: x right, y down, z forward, as ROS ``*_optical_frame``) to the robot frame
  (+x away from the robot, +y its left, +z up, origin on the table top). Optional: ``scene`` (the corpus scene a
  simulator frame shows), ``noise`` (the depth-noise model applied), ``near``/``far`` (metres).

Without ``camera_to_robot`` the robot frame is *estimated from the depth* (`estimate_table_frame`): the dominant
plane (RANSAC on the back-projected pixels) is the table, +z its normal on the camera's side, the robot stands
on the image's bottom side (+x = the image's up direction projected on the plane, +y = z × x), and the origin
is the middle of the visible table's extent. Commands say so in their output.

Reading validates everything and raises `BadInput` (exit 2) naming the file and what is wrong (8-bit depth,
size mismatch, missing or incomplete ``camera.json``, all-zero depth, no table in view); writing puts all three
files on disk beside their targets before any is renamed into place (`lpmtool.atomic.atomic_write_files`), so a
failed write leaves the folder as it was.

`load_observation(scene_or_folder, noise, seed)` is the one entry point the commands use: a scene id (or a
scene spec file) gives the cached simulator render, a folder gives the frame on disk; both can get the
depth-noise model of `lpmtool.world.noise`.
"""

from __future__ import annotations

import contextlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lpmtool.errors import BadInput
from lpmtool.observation import DEPTH_UNIT, Camera, Observation

RGB_FILE, DEPTH_FILE, CAMERA_FILE = "rgb.png", "depth.png", "camera.json"
#: the depth unit of saved simulator renders: TUM RGB-D's 5000 units per metre (0.2 mm; at most 13.1 m), which is
#: perception's own resolution (`lpmtool.observation.DEPTH_UNIT`): a saved render is perceived like the original
RENDER_DEPTH_SCALE = DEPTH_UNIT
#: the depth unit of saved noisy renders: millimetres, as Kinect (OpenNI) and RealSense drivers write them
SENSOR_DEPTH_SCALE = 0.001
REQUIRED_KEYS = ("width", "height", "fx", "fy", "cx", "cy", "depth_scale")
MIN_VALID_FRACTION = 0.01  # a frame with fewer valid depth pixels than this cannot show a table


@dataclass(frozen=True)
class FolderInfo:
    """What `read_observation` learnt besides the observation itself."""

    folder: Path
    depth_scale: float
    scene: str | None  # the corpus scene recorded by ``scenes render --save`` (None for real frames)
    noise: dict | None
    estimated_frame: bool  # True: no camera_to_robot, the robot frame was estimated from the depth


# -- writing ---------------------------------------------------------------------------------------------------
def save_observation(observation: Observation, folder: str | Path, *, depth_scale: float = RENDER_DEPTH_SCALE,
                     scene: str | None = None, noise: dict | None = None,
                     with_transform: bool = True) -> Path:
    """Write `observation` as ``rgb.png``, ``depth.png``, ``camera.json`` in `folder` (created; files replaced).

    Depth is rounded to the nearest `depth_scale` unit; NaN (no return) and depths beyond 65535 units are 0.
    `with_transform=False` leaves ``camera_to_robot`` out, as for a sensor whose mounting is unknown.
    """
    import cv2

    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise BadInput(f"{folder}: exists and is not a folder")
    cam = observation.camera
    k = np.asarray(cam.intrinsics, dtype=np.float64)
    depth = np.asarray(observation.depth, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        units = np.where(np.isfinite(depth) & (depth > 0), np.rint(depth / depth_scale), 0)
    units[units > 65535] = 0
    meta: dict[str, Any] = {"width": int(cam.width), "height": int(cam.height), "fx": float(k[0, 0]),
                            "fy": float(k[1, 1]), "cx": float(k[0, 2]), "cy": float(k[1, 2]),
                            "depth_scale": float(depth_scale), "near": float(cam.near), "far": float(cam.far)}
    if with_transform:
        meta["camera_to_robot"] = np.linalg.inv(np.asarray(cam.extrinsics, dtype=np.float64)).tolist()
    if scene is not None:
        meta["scene"] = scene
    if noise is not None:
        meta["noise"] = noise
    from lpmtool.atomic import atomic_write_files

    bgr = cv2.cvtColor(np.ascontiguousarray(observation.rgb[:, :, :3]), cv2.COLOR_RGB2BGR)
    ok_rgb, rgb_png = cv2.imencode(".png", bgr)
    ok_depth, depth_png = cv2.imencode(".png", units.astype(np.uint16))
    if not (ok_rgb and ok_depth):
        raise OSError(f"{folder}: could not encode the PNG files")
    # all three on disk before any is renamed into place: a failed write leaves the folder as it was
    existed = folder.exists()
    try:
        atomic_write_files({folder / RGB_FILE: rgb_png.tobytes(), folder / DEPTH_FILE: depth_png.tobytes(),
                            folder / CAMERA_FILE: (json.dumps(meta, indent=2) + "\n").encode("utf-8")})
    except BaseException:
        if not existed:
            with contextlib.suppress(OSError):
                folder.rmdir()  # the (empty) folder this call made
        raise
    return folder


# -- reading ---------------------------------------------------------------------------------------------------
def _number(meta: dict, key: str, path: Path, positive: bool = True) -> float:
    value = meta[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise BadInput(f"{path}: {key} must be a number, got {value!r}")
    if positive and value <= 0:
        raise BadInput(f"{path}: {key} must be positive, got {value!r}")
    return float(value)


def _read_camera_json(path: Path) -> dict:
    if path.exists() and not path.is_file():
        raise BadInput(f"{path}: not a regular file (a folder, FIFO or device where camera.json belongs)")
    if not path.is_file():
        raise BadInput(f"{path}: missing (an observation folder needs rgb.png, depth.png and camera.json)")
    try:
        meta = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise BadInput(f"{path}: cannot be read ({exc})") from None
    except json.JSONDecodeError as exc:
        raise BadInput(f"{path}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    if not isinstance(meta, dict):
        raise BadInput(f"{path}: must hold a JSON object with {', '.join(REQUIRED_KEYS)}")
    missing = [k for k in REQUIRED_KEYS if k not in meta]
    if missing:
        raise BadInput(f"{path}: incomplete, missing {', '.join(missing)}")
    for key in REQUIRED_KEYS:
        _number(meta, key, path)
    for key in ("width", "height"):
        if float(meta[key]) != int(meta[key]):
            raise BadInput(f"{path}: {key} must be a whole number of pixels, got {meta[key]!r}")
    transform = meta.get("camera_to_robot")
    if transform is not None:
        try:
            m = np.asarray(transform, dtype=np.float64)
        except (TypeError, ValueError):
            m = np.zeros(0)
        if m.shape != (4, 4) or not np.isfinite(m).all():
            raise BadInput(f"{path}: camera_to_robot must be a 4×4 matrix of numbers (rows of 4)")
        rot = m[:3, :3]
        if not np.allclose(m[3], [0, 0, 0, 1], atol=1e-6) or not np.allclose(rot @ rot.T, np.eye(3), atol=1e-4) \
                or np.linalg.det(rot) < 0:
            raise BadInput(f"{path}: camera_to_robot must be a rigid transform (rotation, translation, last row "
                           "0 0 0 1)")
    return meta


#: The largest frame an observation folder may hold (a 4K sensor is 8.3 megapixels): a PNG whose header
#: declares more is refused before decoding (a decompression bomb: a few kB that decode to gigabytes).
MAX_PIXELS = 40_000_000
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _read_png(path: Path):  # noqa: ANN202 - ndarray
    """Decode a PNG of an observation folder: its header checked first (signature, size at most `MAX_PIXELS`,
    the closing IEND chunk present: a truncated file is named as such), libpng's own messages kept off the
    terminal (the one-line error says what is wrong)."""
    import cv2

    from lpmtool.native import swallowed_stderr

    if path.exists() and not path.is_file():
        raise BadInput(f"{path}: not a regular file (a folder, FIFO or device where an image belongs)")
    if not path.is_file():
        raise BadInput(f"{path}: missing (an observation folder needs rgb.png, depth.png and camera.json)")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise BadInput(f"{path}: cannot be read ({exc.strerror})") from None
    if not data.startswith(_PNG_SIGNATURE) or data[12:16] != b"IHDR":
        raise BadInput(f"{path}: not a PNG image")
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    if width * height > MAX_PIXELS:
        raise BadInput(f"{path}: declares {width}×{height} pixels, more than the {MAX_PIXELS:,} an observation "
                       "may have (refused before decoding)")
    if data.rfind(b"IEND", max(0, len(data) - 12)) < 0:
        raise BadInput(f"{path}: a truncated PNG (it does not end with its IEND chunk)")
    with swallowed_stderr():
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise BadInput(f"{path}: a damaged PNG that cannot be decoded")
    return image


def read_observation(folder: str | Path) -> tuple[Observation, FolderInfo]:
    """The observation stored in `folder` (see the module docstring); `BadInput` naming the file when wrong.

    Checks the files only; `load_observation` also checks that a table is in view.
    """
    import cv2

    folder = Path(folder)
    if not folder.is_dir():
        raise BadInput(f"{folder}: not a folder")
    meta = _read_camera_json(folder / CAMERA_FILE)
    rgb_path, depth_path, cam_path = folder / RGB_FILE, folder / DEPTH_FILE, folder / CAMERA_FILE
    rgb = _read_png(rgb_path)
    if rgb.dtype != np.uint8:
        raise BadInput(f"{rgb_path}: must be 8-bit colour, got {rgb.dtype.itemsize * 8}-bit")
    if rgb.ndim != 3 or rgb.shape[2] not in (3, 4):
        raise BadInput(f"{rgb_path}: must be a colour image (3 channels), got "
                       f"{1 if rgb.ndim == 2 else rgb.shape[2]} channel(s)")
    rgb = cv2.cvtColor(rgb[:, :, :3], cv2.COLOR_BGR2RGB)
    raw = _read_png(depth_path)
    if raw.dtype == np.uint8:
        raise BadInput(f"{depth_path}: is 8-bit; depth must be 16-bit (units of depth_scale metres, 0 = none)")
    if raw.dtype != np.uint16:
        raise BadInput(f"{depth_path}: must be 16-bit unsigned, got {raw.dtype}")
    if raw.ndim != 2:
        raise BadInput(f"{depth_path}: must have one channel, got {raw.shape[2]}")
    width, height = int(meta["width"]), int(meta["height"])
    if rgb.shape[:2] != raw.shape:
        raise BadInput(f"{depth_path}: is {raw.shape[1]}×{raw.shape[0]} but {RGB_FILE} is "
                       f"{rgb.shape[1]}×{rgb.shape[0]} (they must be registered, the same size)")
    if raw.shape != (height, width):
        raise BadInput(f"{cam_path}: says {width}×{height} but the images are {raw.shape[1]}×{raw.shape[0]}")
    valid = int(np.count_nonzero(raw))
    if valid == 0:
        raise BadInput(f"{depth_path}: every pixel is 0 (no depth at all)")
    if valid < MIN_VALID_FRACTION * raw.size:
        raise BadInput(f"{depth_path}: only {valid} of {raw.size} pixels have a depth")
    scale = float(meta["depth_scale"])
    depth = raw.astype(np.float32) * np.float32(scale)
    depth[raw == 0] = np.nan
    k = np.array([[float(meta["fx"]), 0.0, float(meta["cx"])], [0.0, float(meta["fy"]), float(meta["cy"])],
                  [0.0, 0.0, 1.0]])
    near = float(meta["near"]) if isinstance(meta.get("near"), (int, float)) else 0.05
    far = float(meta["far"]) if isinstance(meta.get("far"), (int, float)) else 65535 * scale + 1.0
    far = max(far, float(np.nanmax(depth)) * 1.01)  # every stored depth is a return
    transform = meta.get("camera_to_robot")
    scene = meta.get("scene") if isinstance(meta.get("scene"), str) else None
    if transform is not None:
        extrinsics = np.linalg.inv(np.asarray(transform, dtype=np.float64))
        camera = Camera(width=width, height=height, intrinsics=k, extrinsics=extrinsics, near=near, far=far)
        observation = Observation(scene_id=scene or folder.name, rgb=rgb, depth=depth, camera=camera)
    else:
        optical = Camera(width=width, height=height, intrinsics=k, extrinsics=np.eye(4), near=near, far=far)
        observation = Observation(scene_id=scene or folder.name, rgb=rgb, depth=depth, camera=optical)
        try:
            extrinsics = estimate_table_frame(observation)
        except BadInput as exc:
            raise BadInput(f"{depth_path}: {exc}") from None
        camera = Camera(width=width, height=height, intrinsics=k, extrinsics=extrinsics, near=near, far=far)
        observation = Observation(scene_id=observation.scene_id, rgb=rgb, depth=depth, camera=camera)
    noise = meta.get("noise") if isinstance(meta.get("noise"), dict) else None
    return observation, FolderInfo(folder=folder, depth_scale=scale, scene=scene, noise=noise,
                                   estimated_frame=transform is None)


# -- the table frame from the data -----------------------------------------------------------------------------
def estimate_table_frame(observation: Observation, stride: int = 4) -> np.ndarray:
    """World(robot)→camera 4×4 for a frame without a known mounting, estimated from the depth alone.

    The dominant plane of the back-projected pixels (`segmentation.ransac_plane`, seeded, refined by least
    squares) is the
    table; +z is its normal on the camera's side; the robot is on the image's bottom side, so +x (away from the
    robot) is the image's up direction (−y of the optical frame) projected on the plane and +y = z × x (the
    robot's left, i.e. image left); the origin is the middle of the plane's visible extent (0.5–99.5th
    percentiles of its points). `BadInput` when no plane is in view.
    """
    from lpmtool.perception.segmentation import ransac_plane

    depth = np.asarray(observation.depth, dtype=np.float64)
    k = np.asarray(observation.camera.intrinsics, dtype=np.float64)
    h, w = depth.shape
    v, u = np.mgrid[0:h:stride, 0:w:stride]
    z = depth[v, u]
    ok = np.isfinite(z) & (z > 0)
    z, u, v = z[ok], u[ok], v[ok]
    pts = np.stack([(u - k[0, 2]) / k[0, 0] * z, (v - k[1, 2]) / k[1, 1] * z, z], axis=1)
    if len(pts) < 200:
        raise BadInput("no table in view: too few pixels with depth")
    # (not Open3D's segment_plane: threaded, it returns different planes for the same points from call to call)
    normal, offset, inliers = ransac_plane(pts, 0.008, 400)
    if inliers < max(200, 0.1 * len(pts)):
        raise BadInput(f"no table in view: the largest plane holds {inliers} of {len(pts)} sampled pixels")
    if offset < 0:  # the camera (origin of the optical frame) must be on the +z side: normal · 0 + offset > 0
        normal, offset = -normal, -offset
    # The dominant plane may be the floor (it is, in the simulator's wide view): the table is the highest
    # well-supported surface parallel to it, as in `table._horizontal_surface`.
    from lpmtool.perception.segmentation_params import SEGMENTATION_PARAMS
    from lpmtool.perception.table import _horizontal_surface

    level = _horizontal_surface(pts @ normal + offset, SEGMENTATION_PARAMS)
    offset -= level
    for _ in range(3):  # least squares on the points near the plane
        close = pts[np.abs(pts @ normal + offset) < 0.008]
        if len(close) < 200:
            raise BadInput("no table in view: no well-supported plane")
        centre = close.mean(axis=0)
        normal = np.linalg.svd(close - centre, full_matrices=False)[2][2]
        offset = -float(normal @ centre)
        if offset < 0:
            normal, offset = -normal, -offset
    up_image = np.array([0.0, -1.0, 0.0])
    x_axis = up_image - (up_image @ normal) * normal
    if np.linalg.norm(x_axis) < 0.2:
        raise BadInput("no table in view: the dominant plane is seen edge-on (cannot tell the robot's side); "
                       "give camera_to_robot in camera.json")
    x_axis /= np.linalg.norm(x_axis)
    y_axis = np.cross(normal, x_axis)
    rotation = np.stack([x_axis, y_axis, normal])  # rows: robot axes in optical coordinates
    local = (close - centre) @ rotation.T
    mid = [0.5 * float(np.sum(np.percentile(local[:, i], [0.5, 99.5]))) for i in (0, 1)]
    origin = centre + mid[0] * x_axis + mid[1] * y_axis
    origin = origin - float(normal @ origin + offset) * normal  # on the plane
    camera_to_robot = np.eye(4)
    camera_to_robot[:3, :3] = rotation
    camera_to_robot[:3, 3] = -rotation @ origin
    return np.linalg.inv(camera_to_robot)


def _check_table(observation: Observation, where: Path) -> None:
    """`BadInput` naming `where` when perception's table search finds no table in the frame."""
    from lpmtool.errors import WorkFailed
    from lpmtool.perception.cloud import back_project
    from lpmtool.perception.segmentation import SEGMENTATION_PARAMS, fit_table

    h, w = np.asarray(observation.depth).shape
    step = int(SEGMENTATION_PARAMS["sample_stride"])
    grid = (np.arange(0, h, step)[:, None] * w + np.arange(0, w, step)[None, :]).ravel()
    try:
        fit_table(back_project(observation, grid))
    except WorkFailed as exc:
        raise BadInput(f"{where}: no table in view ({exc})") from None


# -- the entry point of the commands ---------------------------------------------------------------------------
def load_observation(scene_or_folder: str, noise: str = "none",
                     seed: int = 0) -> tuple[Observation, str | None, str | None]:
    """The observation a command perceives, the corpus scene it shows (or None) and a note for the output.

    `scene_or_folder`: a scene id (``scene03``) or spec file, for the cached simulator render; or a folder in the
    format above (a real sensor's frame, or one written by ``lpmtool scenes render --save``). The scene id is
    the given one, or the ``scene`` recorded in the folder's ``camera.json`` (None for real frames): it lets
    callers match perceived objects to ground truth for display (``true_id``), never for perception.
    `noise`: ``none``, ``kinect`` or ``realsense`` (`lpmtool.world.noise`), applied with `seed`. The note
    (None when there is nothing to say) says when the robot frame was estimated from the data, and which
    noise was applied.
    """
    from lpmtool.world.noise import apply_noise, check_noise_model

    check_noise_model(noise)
    notes: list[str] = []
    path = Path(scene_or_folder)
    if path.is_dir():
        observation, info = read_observation(path)
        if info.estimated_frame:
            notes.append(f"no camera_to_robot in {path / CAMERA_FILE}: the robot frame is estimated from the "
                         "depth (table plane by RANSAC, +z its normal, the robot on the image's bottom side, "
                         "origin the middle of the visible table)")
        if info.noise:
            notes.append(f"the frame was written with the {info.noise.get('model')} depth-noise model "
                         f"(seed {info.noise.get('seed')})")
        _check_table(observation, path / DEPTH_FILE)
        from lpmtool import world

        scene = info.scene if info.scene in world.list_scenes() else None
    else:
        from lpmtool import world

        spec = world.load_spec(scene_or_folder)
        observation, scene = world.get_observation(spec), spec.id
    if noise != "none":
        observation = apply_noise(observation, noise, seed)
        notes.append(f"depth noise: {noise} model, seed {seed}")
    return observation, scene, "; ".join(notes) or None
