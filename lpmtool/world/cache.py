"""Render cache: ``cache_dir()/renders/<scene id>-<key>.npz`` (never committed, rebuilt on demand).

The key hashes the spec's content, the catalogue file and the renderer and texture versions, so editing any of
them re-renders; renders are deterministic, so a rebuilt file holds the same pixels. Files are written to a
temporary name and renamed, so parallel readers (other engineers' processes, pytest workers) never see half a
file.
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from pathlib import Path

import numpy as np

from lpmtool.observation import Camera, Observation
from lpmtool.paths import cache_dir
from lpmtool.world.catalogue import catalogue
from lpmtool.world.ground_truth import GroundTruth, TrueObject
from lpmtool.world.render import RENDER_VERSION, render
from lpmtool.world.spec import SceneSpec
from lpmtool.world.textures import TEXTURE_VERSION


def render_key(spec: SceneSpec) -> str:
    text = f"{spec.digest}/{catalogue().digest}/{RENDER_VERSION}/{TEXTURE_VERSION}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def render_path(spec: SceneSpec) -> Path:
    return cache_dir() / "renders" / f"{spec.id}-{render_key(spec)}.npz"


def save(path: Path, observation: Observation, truth: GroundTruth) -> None:
    cam = observation.camera
    buffer = io.BytesIO()
    np.savez_compressed(
        buffer, rgb=observation.rgb, depth=observation.depth, intrinsics=cam.intrinsics,
        extrinsics=cam.extrinsics, near_far=np.array([cam.near, cam.far]), instance_mask=truth.instance_mask,
        objects=np.array(json.dumps([o.to_dict() for o in truth.objects])))
    from lpmtool.atomic import atomic_write_bytes

    atomic_write_bytes(path, buffer.getvalue())


def _load(path: Path, scene_id: str, with_truth: bool) -> tuple[Observation, GroundTruth | None]:
    with np.load(path) as z:
        rgb, depth = z["rgb"], z["depth"]
        near, far = (float(v) for v in z["near_far"])
        camera = Camera(width=rgb.shape[1], height=rgb.shape[0], intrinsics=z["intrinsics"],
                        extrinsics=z["extrinsics"], near=near, far=far)
        observation = Observation(scene_id=scene_id, rgb=rgb, depth=depth, camera=camera)
        truth = None
        if with_truth:
            objects = [TrueObject.from_dict(d) for d in json.loads(str(z["objects"]))]
            truth = GroundTruth(scene_id=scene_id, instance_mask=z["instance_mask"], objects=objects)
    return observation, truth


def ensure_rendered(spec: SceneSpec, force: bool = False) -> Path:
    """Render `spec` into the cache unless a current render is already there; returns the file."""
    path = render_path(spec)
    if force or not path.exists():
        observation, truth = render(spec)
        save(path, observation, truth)
    return path


def _load_or_rerender(spec: SceneSpec, with_truth: bool) -> tuple[Observation, GroundTruth | None]:
    path = ensure_rendered(spec)
    try:
        return _load(path, spec.id, with_truth)
    except (OSError, ValueError, KeyError, zipfile.BadZipFile):  # a damaged cache file: render it again
        return _load(ensure_rendered(spec, force=True), spec.id, with_truth)


def cached_observation(spec: SceneSpec) -> Observation:
    return _load_or_rerender(spec, with_truth=False)[0]


def cached_ground_truth(spec: SceneSpec) -> GroundTruth:
    truth = _load_or_rerender(spec, with_truth=True)[1]
    assert truth is not None
    return truth
