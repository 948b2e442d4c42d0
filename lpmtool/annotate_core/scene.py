"""What the annotator sees of a scene: its objects (id, kind, colour, geometry, region, position) and a small
picture of the render with the object ids on it. Headless: the picture is a list of `rich.text.Text` lines of
half-block characters, which the TUI puts in a widget.

Rendering a scene takes PyBullet time, so `WorldScenes` does it only when a scene is first shown and caches
objects and pictures per scene (the TUI calls it from a worker thread). `StaticScenes` serves fixed tables (tests,
or a corpus whose scenes cannot be rendered here).
"""

from __future__ import annotations

import json
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from lpmtool.errors import BadInput, LpmError


@dataclass(frozen=True)
class SceneObject:
    """One true object of a scene, as the object table shows it."""

    id: str
    kind: str
    color: str
    geometry: str
    region: str
    position: tuple[float, float, float]
    label: str | None = None

    def row(self) -> tuple[str, ...]:
        x, y, z = self.position
        return (self.id, self.kind, self.color, self.geometry, self.region, f"{x:+.2f} {y:+.2f} {z:+.2f}")


OBJECT_COLUMNS = ("id", "kind", "colour", "geometry", "region", "x y z (m)")


class SceneSource(Protocol):
    def object_ids(self, scene: str) -> frozenset[str] | None: ...

    def objects(self, scene: str) -> list[SceneObject]: ...

    def picture(self, scene: str, width: int, height: int) -> list[Any] | None: ...


class StaticScenes:
    """Scenes given as data: ``scene -> [SceneObject]`` and optionally ``scene -> RGB array``."""

    def __init__(self, objects: Mapping[str, Sequence[SceneObject]], images: Mapping[str, Any] | None = None) -> None:
        self._objects = {k: list(v) for k, v in objects.items()}
        self._images = dict(images or {})

    @classmethod
    def from_json(cls, path: str | Path) -> StaticScenes:
        """``{"scene": [{"id", "kind", "color", "geometry", "region", "position"}, ...]}``."""
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        return cls({scene: [SceneObject(o["id"], o["kind"], o["color"], o["geometry"], o["region"],
                                        tuple(o["position"]), o.get("label")) for o in objs]
                    for scene, objs in data.items()})

    def object_ids(self, scene: str) -> frozenset[str] | None:
        objs = self._objects.get(scene)
        return None if objs is None else frozenset(o.id for o in objs)

    def scene_objects(self, scene: str) -> frozenset[str]:
        """The resolver `load_corpus(scene_objects=...)` wants."""
        ids = self.object_ids(scene)
        if ids is None:
            raise BadInput(f"unknown scene {scene!r}")
        return ids

    def objects(self, scene: str) -> list[SceneObject]:
        return list(self._objects.get(scene, []))

    def picture(self, scene: str, width: int, height: int) -> list[Any] | None:
        rgb = self._images.get(scene)
        if rgb is None:
            return None
        return half_block_lines(rgb, width, height)


class WorldScenes:
    """Scenes from `lpmtool.world` (``<corpus>/scenes/<id>.json`` first, for generated corpora), cached."""

    def __init__(self, corpus_dir: str | Path | None = None) -> None:
        self.corpus_dir = Path(corpus_dir) if corpus_dir is not None else None
        self._lock = threading.Lock()
        self._truth: dict[str, Any] = {}
        self._pictures: dict[tuple[str, int, int], list[Any] | None] = {}
        self._ids: dict[str, frozenset[str]] = {}

    def _spec(self, scene: str) -> Any:
        local = self.corpus_dir / "scenes" / f"{scene}.json" if self.corpus_dir is not None else None
        return local if local is not None and local.exists() else scene

    def object_ids(self, scene: str) -> frozenset[str] | None:
        if scene not in self._ids:
            try:
                from lpmtool import world

                self._ids[scene] = frozenset(str(o.id) for o in world.load_spec(self._spec(scene)).objects)
            except (ImportError, AttributeError, LpmError):
                return None
        return self._ids[scene]

    def _ground_truth(self, scene: str) -> Any:
        with self._lock:  # one render at a time; PyBullet is not thread-safe
            if scene not in self._truth:
                from lpmtool import world

                spec = world.load_spec(self._spec(scene))
                self._truth[scene] = (world.get_ground_truth(spec), world.get_observation(spec))
            return self._truth[scene]

    def objects(self, scene: str) -> list[SceneObject]:
        truth, _ = self._ground_truth(scene)
        return [SceneObject(str(o.id), str(o.kind), str(o.color), str(o.geometry), str(o.region),
                            tuple(float(v) for v in o.position), getattr(o, "label", None)) for o in truth.objects]

    def picture(self, scene: str, width: int, height: int) -> list[Any] | None:
        key = (scene, width, height)
        if key not in self._pictures:
            truth, obs = self._ground_truth(scene)
            labels = object_label_positions(truth.instance_mask, [str(o.id) for o in truth.objects])
            self._pictures[key] = half_block_lines(obs.rgb, width, height, labels)
        return self._pictures[key]


def object_label_positions(instance_mask: Any, ids: Sequence[str]) -> dict[str, tuple[int, int]]:
    """Object id -> (row, col) pixel of its mask's centroid (where the picture writes its id)."""
    import numpy as np

    mask = np.asarray(instance_mask)
    out = {}
    for k, oid in enumerate(ids):
        rows, cols = np.nonzero(mask == k)
        if len(rows):
            out[oid] = (int(rows.mean()), int(cols.mean()))
    return out


def half_block_lines(rgb: Any, width: int, height: int,
                     labels: Mapping[str, tuple[int, int]] | None = None) -> list[Any]:
    """The picture as `height` lines of `width` cells; each cell is '▀' with the upper pixel as foreground and the
    lower as background, so a cell shows two pixel rows. Object ids are written over their centroids.

    Uses `lpmtool.world.preview` when the world area provides it (one renderer for `scenes show` and the TUI).
    """
    try:
        from lpmtool.world import preview  # type: ignore[attr-defined]
    except ImportError:
        preview = None
    fn = getattr(preview, "half_block_lines", None) if preview is not None else None
    if fn is not None:
        try:
            return list(fn(rgb, width, height=height, labels=labels))
        except TypeError:
            pass  # another signature: use the local one
    return _half_block_lines(rgb, width, height, labels)


def _half_block_lines(rgb: Any, width: int, height: int, labels: Mapping[str, tuple[int, int]] | None) -> list[Any]:
    import numpy as np
    from rich.style import Style
    from rich.text import Text

    img = np.asarray(rgb)[..., :3]
    h, w = img.shape[:2]
    scale = min(width / w, 2 * height / h)
    cols, rows = max(1, int(w * scale)), max(2, int(h * scale) // 2 * 2)
    ys = np.minimum((np.arange(rows) + 0.5) / scale, h - 1).astype(int)
    xs = np.minimum((np.arange(cols) + 0.5) / scale, w - 1).astype(int)
    small = img[ys][:, xs]
    chars = [["▀"] * cols for _ in range(rows // 2)]
    overlay: dict[tuple[int, int], str] = {}
    for oid, (r, c) in (labels or {}).items():
        line, col = min(int(r * scale) // 2, rows // 2 - 1), min(int(c * scale), cols - 1)
        start = max(0, min(col - len(oid) // 2, cols - len(oid)))
        for i, ch in enumerate(oid):
            overlay[(line, start + i)] = ch
    out = []
    for line in range(rows // 2):
        text = Text()
        top, bottom = small[2 * line], small[2 * line + 1]
        for c in range(cols):
            t, b = top[c], bottom[c]
            if (line, c) in overlay:
                text.append(overlay[(line, c)], Style(color="black", bgcolor="white", bold=True))
            else:
                text.append(chars[line][c], Style(color=f"rgb({t[0]},{t[1]},{t[2]})",
                                                  bgcolor=f"rgb({b[0]},{b[1]},{b[2]})"))
        out.append(text)
    return out
