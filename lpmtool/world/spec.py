"""Scene specs: the arrangement of objects on the table, as JSON data (``scenes/sceneNN.json``).

A spec says where each object is put down (x, y and yaw in the world/robot frame of `lpmtool.observation`,
before physics settles it), which catalogue kind and colour it is, and its scale. The format is documented in
``scenes/README.md`` and ``scenes/schema.json``; `parse_spec` checks it and reports the first problem as
``BadInput("scenes/scene03.json: objects[4].kind: unknown kind 'gearz'; did you mean 'gear'?")``.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from lpmtool.errors import BadInput, did_you_mean
from lpmtool.output import display_path
from lpmtool.symbols.vocabulary import COLORS
from lpmtool.world.catalogue import Kind, catalogue

SPEC_VERSION = 1
_ID = re.compile(r"^o[1-9][0-9]*$")
_SCENE_ID = re.compile(r"^[A-Za-z0-9_.-]+$")


@dataclass(frozen=True)
class ObjectSpec:
    id: str  # "o1", ...: the true object id used by the corpus and the evaluators
    kind: str  # catalogue key
    color: str  # cd value (a YCB kind's own colour)
    x: float  # metres, world frame, +x away from the robot
    y: float  # metres, +y the robot's left
    yaw: float = 0.0  # radians about +z
    scale: float = 1.0
    occluded: bool = False  # the generator could not make it visible (>= MIN_VISIBLE_PIXELS) in the render
    # A full pose (clutter scenes, `scenes generate --clutter`): the centre's height and the orientation
    # (quaternion x, y, z, w) the object is put down with, as physics settled it; `yaw` is then ignored.
    z: float | None = None
    orientation: tuple[float, float, float, float] | None = None

    @property
    def kind_entry(self) -> Kind:
        return catalogue().kind(self.kind)

    @property
    def size(self) -> np.ndarray:
        """Extent (x, y, z) in the object's own frame, metres."""
        return np.asarray(self.kind_entry.size) * self.scale

    def footprint(self, margin: float = 0.0) -> np.ndarray:
        """Convex polygon (K, 2) of the object's outline on the table, grown by `margin` metres."""
        sx, sy, _ = self.size
        if self.kind_entry.shape in ("box",) or abs(sx - sy) > 1e-9:
            hx, hy = sx / 2 + margin, sy / 2 + margin
            local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
        else:  # round: a 24-gon around the circle (circumscribed, so it never under-reports overlap)
            t = np.arange(24) * 2 * np.pi / 24
            r = (sx / 2 + margin) / np.cos(np.pi / 24)
            local = np.stack([r * np.cos(t), r * np.sin(t)], 1)
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return local @ np.array([[c, s], [-s, c]]) + np.array([self.x, self.y])

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"id": self.id, "kind": self.kind, "color": self.color,
                             "position": [round(self.x, 4), round(self.y, 4)], "yaw": round(self.yaw, 4),
                             "scale": round(self.scale, 4)}
        if self.z is not None:
            d["z"] = round(self.z, 5)
        if self.orientation is not None:
            d["orientation"] = [round(q, 6) for q in self.orientation]
        if self.occluded:
            d["occluded"] = True
        return d


@dataclass(frozen=True)
class SceneSpec:
    id: str
    table_size: tuple[float, float]  # x (depth, away from the robot), y (width), metres
    objects: tuple[ObjectSpec, ...]
    seed: int | None = None
    description: str = ""
    source: str = field(default="", compare=False)  # file it was read from, for messages

    @property
    def complexity(self) -> int:
        """World complexity as in the paper: the number of objects on the table."""
        return len(self.objects)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"version": SPEC_VERSION, "id": self.id}
        if self.description:
            d["description"] = self.description
        if self.seed is not None:
            d["seed"] = self.seed
        d["table"] = {"size": [round(v, 4) for v in self.table_size]}
        d["objects"] = [o.to_dict() for o in self.objects]
        return d

    def to_json(self) -> str:
        """Canonical text: one object per line, so diffs of a spec stay readable."""
        d = self.to_dict()
        objects = d.pop("objects")
        head = ",\n".join(f"  {json.dumps(k)}: {json.dumps(v)}" for k, v in d.items())
        lines = ",\n".join("    " + json.dumps(o) for o in objects)
        return f'{{\n{head},\n  "objects": [\n{lines}\n  ]\n}}\n'

    @property
    def digest(self) -> str:
        """Content hash (ignores the file it came from): part of the render cache key."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()

    def with_objects(self, objects: list[ObjectSpec] | tuple[ObjectSpec, ...]) -> SceneSpec:
        return replace(self, objects=tuple(objects))


def read_spec(path: Path | str) -> SceneSpec:
    """Read and validate a spec file; every problem is a one-line `BadInput` naming the file."""
    p = Path(path)
    where = display_path(p)
    if p.exists() and not p.is_file():  # a folder, or a FIFO that would block the read forever
        raise BadInput(f"{where}: not a spec file ({'a folder' if p.is_dir() else 'not a regular file'})")
    try:
        raw = json.loads(p.read_text())
    except FileNotFoundError:
        raise BadInput(f"{where}: no such file") from None
    except json.JSONDecodeError as exc:
        raise BadInput(f"{where}: not JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None
    return parse_spec(raw, where)


def parse_spec(raw: Any, where: str = "<spec>") -> SceneSpec:
    """Validate a spec given as parsed JSON (see ``scenes/schema.json``) and build the `SceneSpec`."""

    def fail(path: str, message: str) -> BadInput:
        return BadInput(f"{where}: {path}: {message}" if path else f"{where}: {message}")

    scene_id, seed, description = _parse_header(raw, fail)
    table = raw["table"]
    if not isinstance(table, dict) or set(table) - {"size"} or "size" not in table:
        raise fail("table", 'expected {"size": [x, y]}')
    size = _vector(table["size"], 2, "table.size", fail)
    if min(size) <= 0 or max(size) > 10:
        raise fail("table.size", f"sizes must be in (0, 10] metres, got {size}")
    half = np.array(size) / 2

    if not isinstance(raw["objects"], list) or not raw["objects"]:
        raise fail("objects", "expected a non-empty list")
    cat = catalogue()
    seen: set[str] = set()
    objects = [_parse_object(o, f"objects[{i}]", cat, seen, half, fail) for i, o in enumerate(raw["objects"])]
    _check_layout(objects, fail)
    return SceneSpec(id=scene_id, table_size=(size[0], size[1]), objects=tuple(objects), seed=seed,
                     description=description, source=where)


def _parse_header(raw: Any, fail: Any) -> tuple[str, int | None, str]:
    """The spec's id, seed and description, after its top-level fields are checked."""
    if not isinstance(raw, dict):
        raise fail("", "a scene spec is a JSON object")
    allowed = {"version", "id", "description", "seed", "table", "objects"}
    for key in raw:
        if key not in allowed:
            raise fail(key, f"unknown field{did_you_mean(key, allowed)}")
    for key in ("id", "table", "objects"):
        if key not in raw:
            raise fail("", f"missing field {key!r}")
    if raw.get("version", SPEC_VERSION) != SPEC_VERSION:
        raise fail("version", f"unsupported version {raw['version']!r} (this lpmtool reads {SPEC_VERSION})")
    scene_id = raw["id"]
    if not isinstance(scene_id, str) or not _SCENE_ID.match(scene_id):
        raise fail("id", f"expected a name of letters, digits, '_', '-' or '.', got {scene_id!r}")
    seed = raw.get("seed")
    if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool) or seed < 0):
        raise fail("seed", f"expected a non-negative integer, got {seed!r}")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise fail("description", "expected a string")

    return scene_id, seed, description


def _parse_object(o: Any, at: str, cat: Any, seen: set[str], half: np.ndarray, fail: Any) -> ObjectSpec:
    """One entry of ``objects`` (`at` names it in messages), checked against the catalogue and the table."""
    if not isinstance(o, dict):
        raise fail(at, "expected an object")
    for key in o:
        if key not in {"id", "kind", "color", "position", "yaw", "scale", "occluded", "z", "orientation"}:
            raise fail(f"{at}.{key}", "unknown field")
    for key in ("id", "kind", "position"):
        if key not in o:
            raise fail(at, f"missing field {key!r}")
    oid = o["id"]
    if not isinstance(oid, str) or not _ID.match(oid):
        raise fail(f"{at}.id", f"expected 'o1', 'o2', ..., got {oid!r}")
    if oid in seen:
        raise fail(f"{at}.id", f"duplicate id {oid!r}")
    seen.add(oid)
    kind_name = o["kind"]
    if not isinstance(kind_name, str) or kind_name not in cat.kinds:
        raise fail(f"{at}.kind", f"unknown kind {kind_name!r}{did_you_mean(str(kind_name), cat.kinds)}")
    kind = cat.kind(kind_name)
    color = o.get("color", kind.default_color if len(kind.colors) == 1 else None)
    if color is None:
        raise fail(at, f"missing field 'color' (kind {kind_name!r} comes in {', '.join(kind.colors)})")
    if color not in COLORS:
        raise fail(f"{at}.color", f"unknown colour {color!r}{did_you_mean(str(color), COLORS)}")
    if color not in kind.colors:
        raise fail(f"{at}.color", f"a {kind_name} is {' or '.join(kind.colors)}, not {color}")
    x, y = _vector(o["position"], 2, f"{at}.position", fail)
    yaw = _number(o.get("yaw", 0.0), f"{at}.yaw", fail)
    scale = _number(o.get("scale", 1.0), f"{at}.scale", fail)
    if scale <= 0:
        raise fail(f"{at}.scale", f"must be positive, got {scale}")
    lo, hi = kind.scale_range
    if not lo - 1e-9 <= scale <= hi + 1e-9:
        raise fail(f"{at}.scale", f"{scale} is outside {lo}..{hi} for kind {kind_name!r}")
    occluded = o.get("occluded", False)
    if not isinstance(occluded, bool):
        raise fail(f"{at}.occluded", f"expected true or false, got {occluded!r}")
    z = o.get("z")
    if z is not None:
        z = _number(z, f"{at}.z", fail)
        if not 0 < z < 2:
            raise fail(f"{at}.z", f"expected a height above the table in (0, 2) m, got {z}")
    quat = o.get("orientation")
    if quat is not None:
        quat = _vector(quat, 4, f"{at}.orientation", fail)
        norm = float(np.linalg.norm(quat))
        if abs(norm - 1) > 1e-3:
            raise fail(f"{at}.orientation", f"expected a unit quaternion [x, y, z, w], got norm {norm:.4f}")
        quat = tuple(q / norm for q in quat)
    if (z is None) != (quat is None):
        raise fail(at, "give both 'z' and 'orientation' (a settled pose) or neither")
    obj = ObjectSpec(id=oid, kind=kind_name, color=color, x=x, y=y, yaw=yaw, scale=scale, occluded=occluded,
                     z=z, orientation=quat)
    # a settled pose (lying, leaning) has no upright footprint: its centre must be on the table
    fp = obj.footprint() if quat is None else np.array([[x, y]])
    if np.any(np.abs(fp) > half + 1e-6):
        raise fail(f"{at}.position", f"{oid} ({kind_name}) at ({x}, {y}) is off the table "
                   f"(|x| <= {half[0]}, |y| <= {half[1]} for its whole outline)")
    return obj



def _check_layout(objects: list[ObjectSpec], fail: Any) -> None:
    """No two upright footprints overlap (a settled pile may touch), and no gear shares a cup's colour."""
    footprints = [o.footprint() for o in objects]
    centres = np.array([[o.x, o.y] for o in objects])
    reach = np.array([np.max(np.linalg.norm(fp - c, axis=1)) for fp, c in zip(footprints, centres, strict=True)])
    for i, a in enumerate(objects):
        near = np.linalg.norm(centres[:i] - centres[i], axis=1) <= reach[:i] + reach[i]  # bounding circles meet
        for j in np.flatnonzero(near):
            if a.z is not None and objects[j].z is not None:
                continue  # settled by physics (a pile): touching and stacking are allowed
            if polygons_overlap(footprints[i], footprints[j]):
                raise fail(f"objects[{i}].position", f"{a.id} overlaps {objects[j].id}")
    colours = {k: {o.color for o in objects if o.kind == k} for k in ("gear", "cup")}
    clash = colours["gear"] & colours["cup"]
    if clash:
        raise fail("objects", f"a gear and a cup of the same colour ({', '.join(sorted(clash))}): "
                   "perception cannot tell them apart")


def _number(v: Any, path: str, fail: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v):
        raise fail(path, f"expected a number, got {v!r}")
    return float(v)


def _vector(v: Any, n: int, path: str, fail: Any) -> tuple[float, ...]:
    if not isinstance(v, list) or len(v) != n:
        raise fail(path, f"expected a list of {n} numbers, got {v!r}")
    return tuple(_number(c, f"{path}[{k}]", fail) for k, c in enumerate(v))


def polygons_overlap(a: np.ndarray, b: np.ndarray, gap: float = 0.0) -> bool:
    """Separating-axis test for convex polygons; True unless some edge normal separates them by >= `gap`.

    With ``gap > 0`` the test is conservative (corner-to-corner distances may exceed the gap and still count
    as overlapping), which is what object placement wants.
    """
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.stack([edges[:, 1], -edges[:, 0]], 1)
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        pa, pb = a @ normals.T, b @ normals.T
        separation = np.maximum(pb.min(axis=0) - pa.max(axis=0), pa.min(axis=0) - pb.max(axis=0))
        if np.any(separation >= gap):
            return False
    return True
