"""The model library of `pd:6dof`: one sampled surface point cloud per catalogue kind, perception data.

Built once from the catalogue's procedural meshes by `lpmtool.shape_library` (``python -m
lpmtool.shape_library``) and shipped as ``lpmtool/data/shape_models.npz``; perception only loads that
file and imports nothing of `lpmtool.world` (a test checks that the shipped file matches the catalogue's
digest, stored in it).

Each model holds, in the object's own frame (centred on its bounding box, as the simulator's bodies are):

- ``points`` (N, 3) and ``normals`` (N, 3): an area-weighted, seeded sample of the surface (an open cup's inside
  included: it is what the camera sees);
- ``extent`` (3,): the bounding box at scale 1; ``scale_range``: the scales an instance may take;
- ``symmetries``: the proper rotations among the 24 that permute the box axes which map the surface onto itself
  (within `shape_library.SYMMETRY_TOL`), found numerically at build time; registration seeds one rotation per class;
- ``spherical``: balls (no rotation is observable);
- ``axial``: True for bodies of revolution with a round section, cups and gears (the gear's 12 teeth, 2 mm deep,
  are ignored): their rotation about the model z axis is not observable, so pose errors ignore it.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from lpmtool.errors import BadInput
from lpmtool.paths import DATA_DIR

LIBRARY_PATH = DATA_DIR / "shape_models.npz"
LIBRARY_VERSION = 2  # bump when the sampling or the stored fields change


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


@lru_cache(maxsize=1)
def library(path: Path = LIBRARY_PATH) -> dict[str, ShapeModel]:
    """The model of every catalogue kind, loaded once per process from the shipped file."""
    try:
        f = np.load(path)
    except OSError as exc:
        raise BadInput(f"{path}: the pose model library is missing ({exc}); rebuild it with "
                       "`python -m lpmtool.shape_library`") from exc
    out = {}
    with f:
        if int(f["version"]) != LIBRARY_VERSION:
            raise BadInput(f"{path}: pose model library version {int(f['version'])}, expected {LIBRARY_VERSION}; "
                           "rebuild it with `python -m lpmtool.shape_library`")
        for name in f["kinds"]:
            name = str(name)
            label = str(f[f"{name}/label"])
            out[name] = ShapeModel(
                kind=name, label=label or None, geometry=str(f[f"{name}/geometry"]),
                points=f[f"{name}/points"].astype(np.float64), normals=f[f"{name}/normals"].astype(np.float64),
                extent=f[f"{name}/extent"], scale_range=tuple(float(v) for v in f[f"{name}/scale_range"]),
                symmetries=f[f"{name}/symmetries"], axial=bool(f[f"{name}/axial"]),
                spherical=bool(f[f"{name}/spherical"]))
    return out
