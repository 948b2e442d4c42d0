"""Procedural triangle meshes with UVs for the catalogue's shapes (PyBullet ``GEOM_MESH`` visual shapes).

Every mesh is centred on its bounding box (so a body's position is its box centre) and textured through one
atlas image per body, whose layout is fixed here and painted by `lpmtool.world.textures`:

- boxes: a 3×2 grid of cells, one per face, in the order of `BOX_FACES` (image row 0 = top of the image);
- round shapes (lathe, sphere, gear): the side wraps the top three quarters of the image (u = angle around the
  axis, v = height), the top cap maps to the bottom-left quarter-square and the bottom cap to the next one.

UV convention (measured on PyBullet 3.2.7's TinyRenderer): texel (column, row) of a W×H image is at
``u = column / W``, ``v = 1 - row / H``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: Box faces in atlas order: (outward normal, image-right axis, image-up axis). The top reads upright from the
#: robot's side (image up = +x, away from the robot); side faces have image up = +z.
BOX_FACES: tuple[tuple[tuple[int, int, int], tuple[int, int, int], tuple[int, int, int]], ...] = (
    ((0, 0, 1), (0, -1, 0), (1, 0, 0)),  # +z top
    ((-1, 0, 0), (0, -1, 0), (0, 0, 1)),  # -x, faces the robot
    ((1, 0, 0), (0, 1, 0), (0, 0, 1)),  # +x
    ((0, -1, 0), (1, 0, 0), (0, 0, 1)),  # -y
    ((0, 1, 0), (-1, 0, 0), (0, 0, 1)),  # +y
    ((0, 0, -1), (0, 1, 0), (1, 0, 0)),  # -z bottom
)
BOX_GRID = (3, 2)  # columns, rows
SIDE_V = (0.25, 1.0)  # v range of the side band of round shapes
TOP_CAP_UV = (0.0, 0.0, 0.25, 0.25)  # u0, v0, u1, v1
BOTTOM_CAP_UV = (0.25, 0.0, 0.5, 0.25)
_INSET = 0.003  # keeps samples inside their atlas cell (no bleeding across cells)


@dataclass(frozen=True)
class Mesh:
    vertices: np.ndarray  # (N, 3) float64, metres, centred on the bounding box
    normals: np.ndarray  # (N, 3)
    uvs: np.ndarray  # (N, 2)
    indices: np.ndarray  # (M, 3) int32, counter-clockwise seen from outside

    @property
    def extent(self) -> np.ndarray:
        return self.vertices.max(axis=0) - self.vertices.min(axis=0)


class _Builder:
    def __init__(self) -> None:
        self.v: list[np.ndarray] = []
        self.n: list[np.ndarray] = []
        self.uv: list[np.ndarray] = []
        self.tri: list[np.ndarray] = []
        self.count = 0

    def add(self, vertices: np.ndarray, normals: np.ndarray, uvs: np.ndarray, triangles: np.ndarray) -> None:
        self.v.append(np.asarray(vertices, float))
        self.n.append(np.asarray(normals, float))
        self.uv.append(np.asarray(uvs, float))
        self.tri.append(np.asarray(triangles, np.int64) + self.count)
        self.count += len(vertices)

    def build(self) -> Mesh:
        v = np.concatenate(self.v)
        n = np.concatenate(self.n)
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        tri = np.concatenate(self.tri)
        tri = _orient(v, n, tri)
        centre = (v.max(axis=0) + v.min(axis=0)) / 2
        return Mesh(vertices=v - centre, normals=n, uvs=np.clip(np.concatenate(self.uv), 0, 1),
                    indices=tri.astype(np.int32))


def _orient(v: np.ndarray, n: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Flip triangles whose winding disagrees with their vertex normals (the renderer culls back faces)."""
    a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
    face = np.cross(b - a, c - a)
    flip = np.einsum("ij,ij->i", face, n[tri].sum(axis=1)) < 0
    out = tri.copy()
    out[flip, 1], out[flip, 2] = tri[flip, 2], tri[flip, 1]
    return out


def _grid_triangles(rows: int, cols: int) -> np.ndarray:
    """Two triangles per cell of a (rows × cols) vertex grid stored row-major."""
    r, c = np.meshgrid(np.arange(rows - 1), np.arange(cols - 1), indexing="ij")
    i0 = (r * cols + c).ravel()
    i1, i2, i3 = i0 + 1, i0 + cols + 1, i0 + cols
    return np.concatenate([np.stack([i0, i1, i2], 1), np.stack([i0, i2, i3], 1)])


def _cell_uv(rect: tuple[float, float, float, float], s: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Map s, t in [0, 1] into an atlas rectangle (u0, v0, u1, v1), inset against bleeding."""
    u0, v0, u1, v1 = rect
    return np.stack([u0 + _INSET + (u1 - u0 - 2 * _INSET) * s, v0 + _INSET + (v1 - v0 - 2 * _INSET) * t], 1)


def box_cell_rect(face: int) -> tuple[float, float, float, float]:
    """Atlas rectangle (u0, v0, u1, v1) of box face `face` (index into `BOX_FACES`)."""
    cols, rows = BOX_GRID
    col, row = face % cols, face // cols
    return (col / cols, 1 - (row + 1) / rows, (col + 1) / cols, 1 - row / rows)


def box_mesh(size: Sequence[float]) -> Mesh:
    half = np.asarray(size, float) / 2
    b = _Builder()
    for k, (normal, right, up) in enumerate(BOX_FACES):
        nrm, r, u = (np.asarray(x, float) for x in (normal, right, up))
        centre = nrm * half
        hr, hu = abs(r @ half), abs(u @ half)
        st = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
        corners = centre + (st[:, :1] * 2 - 1) * hr * r + (st[:, 1:] * 2 - 1) * hu * u
        b.add(corners, np.tile(nrm, (4, 1)), _cell_uv(box_cell_rect(k), st[:, 0], st[:, 1]),
              np.array([[0, 1, 2], [0, 2, 3]]))
    return b.build()


def _superellipse(power: float, segments: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit super-ellipse |x|^p + |y|^p = 1 sampled at `segments`+1 angles (seam duplicated), with normals."""
    theta = np.linspace(0, 2 * np.pi, segments + 1)
    c, s = np.cos(theta), np.sin(theta)
    e = 2.0 / power
    x, y = np.sign(c) * np.abs(c) ** e, np.sign(s) * np.abs(s) ** e
    # Outward normal of |x|^p + |y|^p = 1 is the gradient (sign(x)|x|^(p-1), sign(y)|y|^(p-1)).
    nx, ny = np.sign(x) * np.abs(x) ** (power - 1), np.sign(y) * np.abs(y) ** (power - 1)
    norm = np.maximum(np.hypot(nx, ny), 1e-12)
    return theta, np.stack([x, y], 1), np.stack([nx / norm, ny / norm], 1)


def lathe_mesh(profile: Sequence[tuple[float, float]], size: Sequence[float], section_power: float = 2.0,
               segments: int = 48, smooth: bool = False) -> Mesh:
    """Surface swept by a profile of (radius fraction, height fraction) points around the vertical axis.

    The cross-section is a super-ellipse with half-axes size[0]/2, size[1]/2 (times the radius fraction); the
    height is size[2]. Each profile segment is its own band, so profile corners stay sharp (a can's rim);
    `smooth` gives every vertex its radial normal instead (a sphere).
    """
    a, bb, height = size[0] / 2, size[1] / 2, size[2]
    theta, sec, sec_n = _superellipse(section_power, segments)
    prof = np.asarray(profile, float)
    builder = _Builder()
    for (r0, z0), (r1, z1) in zip(prof[:-1], prof[1:], strict=True):
        rs, zs = np.array([r0, r1]), np.array([z0, z1]) * height
        pos = np.stack([rs[:, None] * a * sec[None, :, 0], rs[:, None] * bb * sec[None, :, 1],
                        np.broadcast_to(zs[:, None], (2, len(theta)))], -1).reshape(-1, 3)
        dr, dz = (r1 - r0) * max(a, bb), (z1 - z0) * height
        if smooth:
            radial = pos - np.array([0.0, 0.0, height / 2])
            normals = radial / np.maximum(np.linalg.norm(radial, axis=1, keepdims=True), 1e-12)
        else:
            n_r, n_z = dz, -dr  # the profile direction turned by -90° in the (r, z) plane
            normals = np.concatenate([np.stack([n_r * sec_n[:, 0], n_r * sec_n[:, 1],
                                                np.full(len(theta), n_z)], 1)] * 2)
        horizontal = abs(dz) < 1e-9 and not smooth
        if horizontal:
            rect = TOP_CAP_UV if n_z > 0 else BOTTOM_CAP_UV
            uv = _cell_uv(rect, (pos[:, 0] / a + 1) / 2, (pos[:, 1] / bb + 1) / 2)
        else:
            s = np.tile(theta / (2 * np.pi), 2)
            t = np.repeat(np.array([z0, z1]), len(theta))
            uv = _cell_uv((0.0, SIDE_V[0], 1.0, SIDE_V[1]), s, t)
        builder.add(pos, normals, uv, _grid_triangles(2, len(theta)))
    return builder.build()


def cylinder_profile(profile: Sequence[Sequence[float]]) -> list[tuple[float, float]]:
    """A closed solid's lathe profile from the catalogue's side rings [[height, radius], ...] (caps added)."""
    rings = [(float(r), float(z)) for z, r in profile]
    return [(0.0, rings[0][1]), *rings, (0.0, rings[-1][1])]


def sphere_mesh(diameter: float, rings: int = 18, segments: int = 40) -> Mesh:
    phi = np.linspace(0, np.pi, rings + 1)
    profile = [(float(np.sin(p)), float((1 - np.cos(p)) / 2)) for p in phi]
    return lathe_mesh(profile, (diameter, diameter, diameter), segments=segments, smooth=True)


def cup_mesh(size: Sequence[float], wall: float) -> Mesh:
    """An open-topped cup: outer wall, rim, inner wall and inner floor (so the inside is visible)."""
    radius = size[0] / 2
    w = wall / radius
    floor = wall / size[2]
    profile = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (1 - w, 1.0), (1 - w, floor), (0.0, floor)]
    return lathe_mesh(profile, size)


def gear_outline(teeth: int, tooth_depth: float, samples_per_tooth: int = 8) -> np.ndarray:
    """Unit-radius gear outline: trapezoidal teeth of radial depth `tooth_depth` (fraction of the radius)."""
    t = np.linspace(0, 1, samples_per_tooth, endpoint=False)
    # Within one tooth pitch: root (0-0.3), flank up (0.3-0.4), tip (0.4-0.7), flank down (0.7-0.8), root.
    r = np.interp(t, [0, 0.25, 0.4, 0.65, 0.8, 1.0], [0, 0, 1, 1, 0, 0])
    radius = 1 - tooth_depth + tooth_depth * np.tile(r, teeth)
    theta = (np.arange(teeth * samples_per_tooth) / (teeth * samples_per_tooth)) * 2 * np.pi
    return np.stack([radius * np.cos(theta), radius * np.sin(theta)], 1)


def gear_mesh(size: Sequence[float], teeth: int, tooth_depth: float) -> Mesh:
    """A spur gear: the toothed outline extruded to size[2], flat-shaded sides, fan caps."""
    outline = gear_outline(teeth, tooth_depth) * np.array([size[0] / 2, size[1] / 2])
    h = size[2]
    m = len(outline)
    builder = _Builder()
    nxt = np.roll(outline, -1, axis=0)
    for k in range(m):  # one flat quad per outline edge, so tooth flanks stay crisp
        p0, p1 = outline[k], nxt[k]
        edge = p1 - p0
        nrm = np.array([edge[1], -edge[0], 0.0])
        quad = np.array([[*p0, 0], [*p1, 0], [*p1, h], [*p0, h]])
        s = np.array([k, k + 1, k + 1, k]) / m
        builder.add(quad, np.tile(nrm, (4, 1)), _cell_uv((0.0, SIDE_V[0], 1.0, SIDE_V[1]), s,
                                                          np.array([0, 0, 1, 1.0])),
                    np.array([[0, 1, 2], [0, 2, 3]]))
    for z, rect, nz in ((h, TOP_CAP_UV, 1.0), (0.0, BOTTOM_CAP_UV, -1.0)):
        pts = np.concatenate([[[0.0, 0.0]], outline])
        verts = np.column_stack([pts, np.full(len(pts), z)])
        idx = np.arange(1, m + 1)
        tri = np.stack([np.zeros(m, int), idx, np.roll(idx, -1)], 1)
        uv = _cell_uv(rect, (pts[:, 0] / (size[0] / 2) + 1) / 2, (pts[:, 1] / (size[1] / 2) + 1) / 2)
        builder.add(verts, np.tile([0, 0, nz], (len(pts), 1)), uv, tri)
    return builder.build()
