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
            rgb, labels = crop_to_objects(obs.rgb, truth.instance_mask, object_label_positions(truth))
            self._pictures[key] = half_block_lines(rgb, width, height, labels)
        return self._pictures[key]


def object_label_positions(truth: Any) -> dict[str, tuple[float, float]]:
    """Object id -> (column, row) pixel centroid of its visible pixels (where the picture writes its id)."""
    out = {}
    for k, obj in enumerate(truth.objects):
        centre = truth.pixel_centroid(k)
        if centre is not None:
            out[str(obj.id)] = centre
    return out


def crop_to_objects(rgb: Any, instance_mask: Any, labels: Mapping[str, tuple[float, float]],
                    margin: float = 0.08) -> tuple[Any, dict[str, tuple[float, float]]]:
    """Crop the render to the objects' pixels (plus a margin): a 46x11-cell picture of the whole frame spends
    most of its cells on the floor, and the ids overlap."""
    import numpy as np

    rows, cols = np.nonzero(np.asarray(instance_mask) >= 0)
    if len(rows) == 0:
        return rgb, dict(labels)
    h, w = rgb.shape[:2]
    mr, mc = int(margin * h), int(margin * w)
    r0, r1 = max(0, rows.min() - mr), min(h, rows.max() + 1 + mr)
    c0, c1 = max(0, cols.min() - mc), min(w, cols.max() + 1 + mc)
    return rgb[r0:r1, c0:c1], {k: (c - c0, r - r0) for k, (c, r) in labels.items()}


def half_block_lines(rgb: Any, width: int, height: int,
                     labels: Mapping[str, tuple[float, float]] | None = None) -> list[Any]:
    """The picture in at most `width` x `height` cells of half blocks (two pixel rows a cell), ids written over
    their (column, row) centroids, by the world area's renderer (`lpmtool.world.preview`, also behind
    ``lpmtool scenes show``)."""
    from lpmtool.world.preview import half_block_lines as render

    h, w = rgb.shape[:2]
    cells = max(4, min(width, int(2 * height * w / h)))
    return render(rgb, cells, labels=labels)[:height]
