"""The model library of `pd:6dof`: one sampled surface point cloud per catalogue kind, perception data.

Built once from the catalogue's procedural meshes (`lpmtool.world.render.object_mesh` at scale 1: pure
geometry, no simulator) and shipped as ``lpmtool/data/shape_models.npz``; when that file is missing or was
built from another catalogue (its digest is stored in it), the library is rebuilt into the cache
(``.cache/shape_models-<digest>.npz``) with a message on stderr. Perception only ever loads the file.

Each model holds, in the object's own frame (centred on its bounding box, as the simulator's bodies are):

- ``points`` (N, 3) and ``normals`` (N, 3): an area-weighted, seeded sample of the surface (an open cup's inside
  included: it is what the camera sees);
- ``extent`` (3,): the bounding box at scale 1; ``scale_range``: the scales an instance may take;
- ``symmetries``: the proper rotations among the 24 that permute the box axes which map the surface onto itself
  (within `SYMMETRY_TOL`), found numerically at build time; registration seeds one rotation per class;
- ``spherical``: balls (no rotation is observable);
- ``axial``: True for bodies of revolution with a round section, cups and gears (the gear's 12 teeth, 2 mm deep,
  are ignored): their rotation about the model z axis is not observable, so pose errors ignore it.
"""

from __future__ import annotations

import itertools
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from lpmtool.paths import DATA_DIR, cache_dir

LIBRARY_PATH = DATA_DIR / "shape_models.npz"
LIBRARY_VERSION = 1  # bump when the sampling or the stored fields change
POINTS_PER_MODEL = 1500
SYMMETRY_TOL = 0.003  # m: 98th percentile of the nearest-neighbour distances under which a rotation is a symmetry
SAMPLE_SEED = 0


@dataclass(frozen=True)
class ShapeModel:
    kind: str
    label: str | None  # the kind's ld value (None for gears, blocks, balls, cups)
    geometry: str  # gd value
    points: np.ndarray
    normals: np.ndarray
    extent: np.ndarray
    scale_range: tuple[float, float]
    symmetries: np.ndarray  # (S, 3, 3), identity first
    axial: bool
    spherical: bool

    @property
    def scalable(self) -> bool:
        return self.scale_range[1] > self.scale_range[0]


def axis_rotations() -> np.ndarray:
    """The 24 proper rotations that map the coordinate axes onto themselves (signed permutations, det +1)."""
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            m = np.zeros((3, 3))
            for row, (col, sign) in enumerate(zip(perm, signs, strict=True)):
                m[row, col] = sign
            if np.linalg.det(m) > 0:
                out.append(m)
    out.sort(key=lambda m: -np.trace(m))  # identity first
    return np.array(out)


def _sample_surface(vertices: np.ndarray, indices: np.ndarray, n: int, rng: np.random.Generator,
                    ) -> tuple[np.ndarray, np.ndarray]:
    a, b, c = (vertices[indices[:, k]] for k in range(3))
    cross = np.cross(b - a, c - a)
    area = 0.5 * np.linalg.norm(cross, axis=1)
    keep = area > 1e-12
    a, b, c, cross, area = a[keep], b[keep], c[keep], cross[keep], area[keep]
    tri = rng.choice(len(area), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    w = np.stack([1 - s, s * (1 - r2), s * r2], 1)
    pts = w[:, :1] * a[tri] + w[:, 1:2] * b[tri] + w[:, 2:] * c[tri]
    nrm = cross[tri] / np.linalg.norm(cross[tri], axis=1, keepdims=True)
    return pts, nrm


def _symmetries(points: np.ndarray, dense: np.ndarray) -> np.ndarray:
    """The axis rotations under which `points` land on the (densely sampled) surface again."""
    from scipy.spatial import cKDTree

    tree = cKDTree(dense)
    found = [r for r in axis_rotations() if float(np.quantile(tree.query(points @ r.T)[0], 0.98)) < SYMMETRY_TOL]
    return np.array(found)


def build_library() -> dict[str, np.ndarray]:
    """Sample every catalogue kind's mesh (deterministic): the arrays stored in the library file."""
    from lpmtool.world.catalogue import catalogue
    from lpmtool.world.render import object_mesh

    cat = catalogue()
    rng = np.random.default_rng(SAMPLE_SEED)
    arrays: dict[str, np.ndarray] = {"version": np.array(LIBRARY_VERSION), "digest": np.array(cat.digest),
                                     "kinds": np.array(list(cat.kinds))}
    for name, kind in cat.kinds.items():
        mesh = object_mesh(kind, 1.0)
        tri = mesh.indices.astype(np.int64)
        pts, nrm = _sample_surface(mesh.vertices, tri, POINTS_PER_MODEL, rng)
        dense, _ = _sample_surface(mesh.vertices, tri, 40 * POINTS_PER_MODEL, rng)
        round_section = abs(kind.size[0] - kind.size[1]) < 1e-9
        axial = kind.shape in ("gear", "cup") or (kind.shape == "revolution" and round_section)
        arrays[f"{name}/points"] = pts.astype(np.float32)
        arrays[f"{name}/normals"] = nrm.astype(np.float32)
        arrays[f"{name}/extent"] = mesh.extent
        arrays[f"{name}/scale_range"] = np.asarray(kind.scale_range, float)
        arrays[f"{name}/symmetries"] = _symmetries(pts, dense)
        arrays[f"{name}/axial"] = np.array(axial)
        arrays[f"{name}/spherical"] = np.array(kind.shape == "sphere")
    return arrays


def write_library(path: Path = LIBRARY_PATH) -> Path:
    """Build the library and write it to `path` (the shipped file by default)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **build_library())
    tmp.replace(path)
    return path


def _current(path: Path, digest: str) -> bool:
    if not path.exists():
        return False
    with np.load(path) as f:
        return int(f["version"]) == LIBRARY_VERSION and str(f["digest"]) == digest


@lru_cache(maxsize=1)
def library() -> dict[str, ShapeModel]:
    """The model of every catalogue kind, loaded once per process (rebuilt into the cache when stale)."""
    from lpmtool.world.catalogue import catalogue

    cat = catalogue()
    path = LIBRARY_PATH
    if not _current(path, cat.digest):
        path = cache_dir() / f"shape_models-{cat.digest[:12]}.npz"
        if not _current(path, cat.digest):
            print(f"lpmtool: {LIBRARY_PATH.name} is missing or stale; building the pose model library "
                  f"into {path}", file=sys.stderr)
            write_library(path)
    out = {}
    with np.load(path) as f:
        for name in f["kinds"]:
            name = str(name)
            kind = cat.kind(name)
            out[name] = ShapeModel(
                kind=name, label=kind.label, geometry=kind.geometry,
                points=f[f"{name}/points"].astype(np.float64), normals=f[f"{name}/normals"].astype(np.float64),
                extent=f[f"{name}/extent"], scale_range=tuple(float(v) for v in f[f"{name}/scale_range"]),
                symmetries=f[f"{name}/symmetries"], axial=bool(f[f"{name}/axial"]),
                spherical=bool(f[f"{name}/spherical"]))
    return out


if __name__ == "__main__":  # python -m lpmtool.perception.shape_models: rebuild the shipped file
    print(write_library())
