"""Render cache: ``cache_dir()/renders/<scene id>-<key>.npz`` (never committed, rebuilt on demand).

The key hashes the spec's content, the catalogue file and the renderer and texture versions, so editing any of
them re-renders; renders are deterministic, so a rebuilt file holds the same pixels. Each file carries its key
(an entry ``key``) and is checked on every read: it must be a readable archive (zip CRCs), hold the key it is
named by, and arrays of the shapes and types a render has. A file that fails (emptied, truncated, random bytes,
another render copied over it, wrong shapes) is rendered again once, with a one-line note on stderr; a folder in
its place, or a render that still fails its check, is a one-line `BadInput` naming the file (exit 2). Files are
written through `lpmtool.atomic` (unique temporary name, fsync, rename), so parallel readers (other engineers'
processes, pytest workers) never see half a file. Files written before the key entry existed are named by the
same key and checked for everything else.
"""

from __future__ import annotations

import hashlib
import io
import json
import sys
import zipfile
from pathlib import Path

import numpy as np

from lpmtool.errors import BadInput
from lpmtool.observation import Camera, Observation
from lpmtool.paths import cache_dir
from lpmtool.world.catalogue import catalogue
from lpmtool.world.ground_truth import GroundTruth, TrueObject
from lpmtool.world.render import HEIGHT, RENDER_VERSION, WIDTH, camera_pose, render
from lpmtool.world.spec import SceneSpec
from lpmtool.world.textures import TEXTURE_VERSION


class DamagedRender(Exception):
    """A cached render that fails its check (the message says how)."""


def render_key(spec: SceneSpec) -> str:
    text = f"{spec.digest}/{catalogue().digest}/{RENDER_VERSION}/{TEXTURE_VERSION}"
    pose = camera_pose(spec.table_size)
    if (pose.width, pose.height) != (WIDTH, HEIGHT):  # a table past the 100-object one: its frame's pixels
        text += f"/{pose.width}x{pose.height}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def render_path(spec: SceneSpec) -> Path:
    return cache_dir() / "renders" / f"{spec.id}-{render_key(spec)}.npz"


def save(path: Path, observation: Observation, truth: GroundTruth, key: str | None = None) -> None:
    cam = observation.camera
    buffer = io.BytesIO()
    extra = {"key": np.array(key)} if key is not None else {}
    np.savez_compressed(
        buffer, rgb=observation.rgb, depth=observation.depth, intrinsics=cam.intrinsics,
        extrinsics=cam.extrinsics, near_far=np.array([cam.near, cam.far]), instance_mask=truth.instance_mask,
        objects=np.array(json.dumps([o.to_dict() for o in truth.objects])), **extra)
    from lpmtool.atomic import atomic_write_bytes

    atomic_write_bytes(path, buffer.getvalue())


def _array(z: np.lib.npyio.NpzFile, name: str, ndim: int, kinds: str) -> np.ndarray:
    if name not in z.files:
        raise DamagedRender(f"no {name} array")
    arr = z[name]
    if arr.ndim != ndim or arr.dtype.kind not in kinds:
        raise DamagedRender(f"{name} is {arr.dtype} of shape {arr.shape}")
    return arr


def _load(path: Path, scene_id: str, with_truth: bool, key: str | None = None
          ) -> tuple[Observation, GroundTruth | None]:
    """The render in `path`, checked (`DamagedRender` saying what is wrong)."""
    if path.is_dir():
        raise BadInput(f"{path}: a folder where a cached render belongs; remove it")
    try:
        with np.load(path, allow_pickle=False) as z:
            if key is not None and "key" in z.files and str(z["key"]) != key:
                raise DamagedRender(f"holds the render keyed {str(z['key'])[:16]}, not {key}")
            rgb = _array(z, "rgb", 3, "u")
            depth = _array(z, "depth", 2, "f")
            if rgb.shape[2] != 3 or rgb.dtype != np.uint8 or depth.shape != rgb.shape[:2]:
                raise DamagedRender(f"rgb {rgb.shape} and depth {depth.shape} do not make one frame")
            intrinsics, extrinsics = _array(z, "intrinsics", 2, "f"), _array(z, "extrinsics", 2, "f")
            near_far = _array(z, "near_far", 1, "f")
            if intrinsics.shape != (3, 3) or extrinsics.shape != (4, 4) or near_far.shape != (2,):
                raise DamagedRender("camera arrays of the wrong shape")
            near, far = (float(v) for v in near_far)
            camera = Camera(width=rgb.shape[1], height=rgb.shape[0], intrinsics=intrinsics,
                            extrinsics=extrinsics, near=near, far=far)
            observation = Observation(scene_id=scene_id, rgb=rgb, depth=depth, camera=camera)
            truth = None
            if with_truth:
                mask = _array(z, "instance_mask", 2, "i")
                if mask.shape != rgb.shape[:2]:
                    raise DamagedRender(f"instance_mask {mask.shape} is not the frame's {rgb.shape[:2]}")
                objects = [TrueObject.from_dict(d) for d in json.loads(str(z["objects"]))]
                truth = GroundTruth(scene_id=scene_id, instance_mask=mask, objects=objects)
    except DamagedRender:
        raise
    except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile) as exc:
        raise DamagedRender(f"{type(exc).__name__}: {str(exc)[:80] or 'unreadable'}") from None
    return observation, truth


def _rerender(spec: SceneSpec, path: Path) -> Path:
    observation, truth = render(spec)
    save(path, observation, truth, render_key(spec))
    return path


def check_render(spec: SceneSpec) -> bool:
    """Whether the cache holds a render of `spec` that passes its check (no rendering)."""
    path = render_path(spec)
    if not path.is_file():
        return False
    try:
        _load(path, spec.id, with_truth=True, key=render_key(spec))
    except DamagedRender:
        return False
    return True


def ensure_rendered(spec: SceneSpec, force: bool = False) -> Path:
    """Render `spec` into the cache unless a render that passes its check is already there; returns the file."""
    _load_or_rerender(spec, with_truth=True, force=force)
    return render_path(spec)


def _load_or_rerender(spec: SceneSpec, with_truth: bool, force: bool = False
                      ) -> tuple[Observation, GroundTruth | None]:
    path, key = render_path(spec), render_key(spec)
    if path.is_dir():
        raise BadInput(f"{path}: a folder where a cached render belongs; remove it")
    if not force and path.exists():
        try:
            return _load(path, spec.id, with_truth, key)
        except DamagedRender as exc:  # rebuilt once, saying so
            print(f"lpmtool: note: {path}: a damaged cached render ({exc}); rendering {spec.id} again",
                  file=sys.stderr)
    _rerender(spec, path)
    try:
        return _load(path, spec.id, with_truth, key)
    except DamagedRender as exc:
        raise BadInput(f"{path}: the render just written fails its check ({exc}); is the disk full?") from None


def cached_observation(spec: SceneSpec) -> Observation:
    return _load_or_rerender(spec, with_truth=False)[0]


def cached_ground_truth(spec: SceneSpec) -> GroundTruth:
    truth = _load_or_rerender(spec, with_truth=True)[1]
    assert truth is not None
    return truth
