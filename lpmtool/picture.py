"""The picture of a grounding: the observation's RGB with the world model drawn on it (``ground --png``, the
shell's ``:png``).

Every object of the world model is outlined by its perceived box projected into the image (the ``obb`` or
``aabb`` perception computed, else the axis-aligned box of the object's segmented points; the bounding rectangle
of its pixels for a frame without points) and labelled with its world-model id and, in a simulated scene, the
ground-truth id the perception evaluator matched it to: ``c11 (o12)``, the same ids the text output prints, so an
answer can be checked against ``scenes show --png``. The referent (the objects of the constraints' targets) is
drawn thick in yellow, the candidates of an ambiguous reference in orange, and each place constraint as an
arrow from the object to its landmark, labelled with the relation. A banner on top says the instruction and
the status. The picture has the observation's size (width × height of the RGB).

Headless: OpenCV only (``opencv-python-headless``), no display, no Matplotlib.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from lpmtool.atomic import atomic_write_bytes, check_output_file

# BGR colours (OpenCV)
_OTHER = (200, 200, 200)
_REFERENT = (0, 230, 255)
_CANDIDATE = (0, 140, 255)
_LANDMARK = (255, 200, 0)
_ARROW = (255, 80, 255)


def project(points: np.ndarray, camera: Any) -> np.ndarray:
    """World-frame points (N, 3) -> pixel coordinates (N, 2) through the camera's extrinsics and intrinsics."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    cam = (camera.extrinsics[:3, :3] @ pts.T + camera.extrinsics[:3, 3:4]).T
    z = np.clip(cam[:, 2:3], 1e-6, None)
    uv = (camera.intrinsics @ (cam / z).T).T
    return uv[:, :2]


def _box_corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def object_outline(obj: Any, camera: Any) -> np.ndarray | None:
    """The image polygon (K, 2) of an object's perceived box: convex hull of its projected corners."""
    import cv2

    props = obj.properties
    corners = None
    if "obb" in props:
        center, extent, rotation = (np.asarray(v, dtype=np.float64) for v in props["obb"])
        half = _box_corners(-extent / 2, extent / 2)
        corners = center + half @ rotation.T
    elif "aabb" in props:
        lo, hi = (np.asarray(v, dtype=np.float64) for v in props["aabb"])
        corners = _box_corners(lo, hi)
    elif obj.points is not None and len(obj.points):
        pts = np.asarray(obj.points, dtype=np.float64).reshape(-1, 3)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        lo[2] = min(lo[2], 0.0)  # the camera sees the top and front: the box stands on the table (z = 0)
        corners = _box_corners(lo, hi)
    if corners is not None:
        uv = project(corners, camera)
    elif obj.pixels is not None and len(obj.pixels):
        ys, xs = np.divmod(np.asarray(obj.pixels, dtype=np.int64), camera.width)
        uv = np.array([[xs.min(), ys.min()], [xs.max(), ys.min()], [xs.max(), ys.max()], [xs.min(), ys.max()]],
                      dtype=np.float64)
    else:
        return None
    hull = cv2.convexHull(np.round(uv).astype(np.int32))
    return hull.reshape(-1, 2)


def _anchor(obj: Any, outline: np.ndarray | None, camera: Any) -> tuple[int, int] | None:
    """Where an object is in the image: its projected position, else the centre of its outline."""
    if "position" in obj.properties:
        u, v = project(np.asarray(obj.properties["position"]), camera)[0]
        return int(round(u)), int(round(v))
    if outline is not None:
        u, v = outline.mean(axis=0)
        return int(round(u)), int(round(v))
    return None


def _constraint_objects(constraints: list[str]) -> tuple[set[str], list[tuple[str, str, str]]]:
    """(target ids, place arrows (object, relation, landmark)) of ``constraint:...`` strings."""
    targets: set[str] = set()
    places: list[tuple[str, str, str]] = []
    for c in constraints:
        kind, _, args = c.removeprefix("constraint:").partition("(")
        parts = [p.strip() for p in args.rstrip(")").split(",")]
        if kind == "pick" and parts:
            targets.add(parts[0])
        elif kind == "place" and len(parts) == 3:
            targets.add(parts[0])
            places.append((parts[0], parts[1], parts[2]))
    return targets, places


def render(result: Any, observation: Any) -> np.ndarray:
    """The picture (H, W, 3, uint8 RGB) of a `GroundResult` on the observation it was grounded in."""
    import cv2

    camera = observation.camera
    image = cv2.cvtColor(np.ascontiguousarray(observation.rgb[..., :3], dtype=np.uint8), cv2.COLOR_RGB2BGR)
    height, width = image.shape[:2]
    scale = max(0.35, min(width, height) / 1100)
    targets, places = _constraint_objects(result.constraints)
    landmarks = {b for _, _, b in places}
    candidates = set(result.candidates)
    outlines = {o.id: object_outline(o, camera) for o in result.world_model.objects}
    anchors = {o.id: _anchor(o, outlines[o.id], camera) for o in result.world_model.objects}

    def colour(object_id: str) -> tuple[int, int, int]:
        if object_id in targets:
            return _REFERENT
        if object_id in landmarks:
            return _LANDMARK
        if object_id in candidates:
            return _CANDIDATE
        return _OTHER

    # plain objects first, the ones the answer is about on top
    order = sorted(result.world_model.objects, key=lambda o: colour(o.id) != _OTHER)
    for obj in order:
        outline, col = outlines[obj.id], colour(obj.id)
        thick = 1 if col == _OTHER else 3
        if outline is not None:
            cv2.polylines(image, [outline.reshape(-1, 1, 2)], True, col, thick, cv2.LINE_AA)
    for a, relation, b in places:
        if anchors.get(a) is None or anchors.get(b) is None:
            continue
        cv2.arrowedLine(image, anchors[a], anchors[b], _ARROW, 2, cv2.LINE_AA, tipLength=0.08)
        mid = ((anchors[a][0] + anchors[b][0]) // 2, (anchors[a][1] + anchors[b][1]) // 2)
        _text(image, relation, mid, _ARROW, scale)
    for obj in order:
        outline, col = outlines[obj.id], colour(obj.id)
        true = result.true_id(obj.id)
        label = f"{obj.id} ({true})" if true else obj.id
        if outline is not None:
            top = outline[np.argmin(outline[:, 1])]
            at = (int(outline[:, 0].min()), int(top[1]) - 4)
        elif anchors[obj.id] is not None:
            at = anchors[obj.id]
        else:
            continue
        _text(image, label, at, col, scale)
    banner = f"{result.text}  [{result.mode}: {result.status}]"
    cv2.rectangle(image, (0, 0), (width, int(28 * scale * 2)), (30, 30, 30), -1)
    _text(image, banner, (6, int(20 * scale * 2)), (255, 255, 255), scale * 1.1, background=False)
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def _text(image: np.ndarray, text: str, at: tuple[int, int], colour: tuple[int, int, int], scale: float,
          *, background: bool = True) -> None:
    import cv2

    height, width = image.shape[:2]
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    x = int(min(max(at[0], 1), max(width - tw - 1, 1)))
    y = int(min(max(at[1], th + 1), height - base - 1))
    if background:
        cv2.rectangle(image, (x - 1, y - th - 2), (x + tw + 1, y + base), (0, 0, 0), -1)
    cv2.putText(image, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)


def save(result: Any, observation: Any, path: str | Path) -> Path:
    """Write the picture of `result` as a PNG at `path` (atomically); returns the path."""
    import cv2

    path = check_output_file(path, ".png", "the picture", "--png")
    ok, encoded = cv2.imencode(".png", cv2.cvtColor(render(result, observation), cv2.COLOR_RGB2BGR))
    if not ok:  # pragma: no cover - OpenCV encodes any uint8 image
        raise RuntimeError("OpenCV could not encode the picture")
    return atomic_write_bytes(path, encoded.tobytes())
