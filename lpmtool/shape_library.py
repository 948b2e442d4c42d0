"""Building the pose model library that `lpmtool.perception.shape_models` loads (perception data).

Samples every catalogue kind's procedural mesh (`lpmtool.world.render.object_mesh` at scale 1: pure geometry,
no simulator), finds its symmetries numerically and writes ``lpmtool/data/shape_models.npz`` with the
catalogue's digest. Run ``python -m lpmtool.shape_library`` after a catalogue change (a test fails until
then). It sits above both `lpmtool.world` (it reads the catalogue's meshes) and `lpmtool.perception` (whose
file format it writes), which never import each other (docs/ARCHITECTURE.md); perception only reads the file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lpmtool.perception.shape_models import LIBRARY_PATH, LIBRARY_VERSION, axis_rotations
from lpmtool.world.catalogue import catalogue
from lpmtool.world.render import object_mesh

POINTS_PER_MODEL = 1500
SYMMETRY_TOL = 0.003  # m: 98th percentile of the nearest-neighbour distances under which a rotation is a symmetry
SAMPLE_SEED = 0


def sample_surface(vertices: np.ndarray, indices: np.ndarray, n: int, rng: np.random.Generator,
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
    cat = catalogue()
    rng = np.random.default_rng(SAMPLE_SEED)
    arrays: dict[str, np.ndarray] = {"version": np.array(LIBRARY_VERSION), "digest": np.array(cat.digest),
                                     "kinds": np.array(list(cat.kinds))}
    for name, kind in cat.kinds.items():
        mesh = object_mesh(kind, 1.0)
        tri = mesh.indices.astype(np.int64)
        pts, nrm = sample_surface(mesh.vertices, tri, POINTS_PER_MODEL, rng)
        dense, _ = sample_surface(mesh.vertices, tri, 40 * POINTS_PER_MODEL, rng)
        round_section = abs(kind.size[0] - kind.size[1]) < 1e-9
        axial = kind.shape in ("gear", "cup") or (kind.shape == "revolution" and round_section)
        arrays[f"{name}/points"] = pts.astype(np.float32)
        arrays[f"{name}/normals"] = nrm.astype(np.float32)
        arrays[f"{name}/extent"] = mesh.extent
        arrays[f"{name}/scale_range"] = np.asarray(kind.scale_range, float)
        arrays[f"{name}/symmetries"] = _symmetries(pts, dense)
        arrays[f"{name}/axial"] = np.array(axial)
        arrays[f"{name}/spherical"] = np.array(kind.shape == "sphere")
        arrays[f"{name}/label"] = np.array(kind.label or "")
        arrays[f"{name}/geometry"] = np.array(kind.geometry)
    return arrays


def write_library(path: Path = LIBRARY_PATH) -> Path:
    """Build the library and write it to `path` (the shipped file by default)."""
    import io

    from lpmtool.atomic import atomic_write_bytes

    buffer = io.BytesIO()
    np.savez_compressed(buffer, **build_library())
    return atomic_write_bytes(path, buffer.getvalue())


def current(path: Path = LIBRARY_PATH, digest: str | None = None) -> bool:
    """Is the file at `path` this code's library of the current catalogue?"""
    digest = digest or catalogue().digest
    if not path.exists():
        return False
    with np.load(path) as f:
        return int(f["version"]) == LIBRARY_VERSION and str(f["digest"]) == digest




if __name__ == "__main__":  # python -m lpmtool.shape_library: rebuild the shipped file
    print(write_library())
