"""The robot's world: a table of YCB objects, gears, blocks, balls and cups, simulated and rendered by PyBullet.

Public API (docs/CONTRACTS.md):

- `list_scenes()` — ids of the committed arrangements (``scene01``..``scene10``); `list_clutter_scenes()` —
  the committed clutter piles (``clutter01``..``clutter05`` and the benchmark piles ``pile90000``..);
- `load_spec(scene_id_or_path)` — a validated `SceneSpec`; `generate_spec(n_objects, seed)` — a new one;
- `get_observation(scene)` — RGB-D + camera (cached render): what perception may see;
- `get_ground_truth(scene)` — instance mask and `TrueObject` table: for evaluators and the gold annotator only;
- `render(spec)` — both, uncached.

Perception code must take an `Observation` and never import ground truth from here.
"""

from __future__ import annotations

from pathlib import Path

# Load the submodule `render` before the function of the same name is defined below: importing a submodule
# binds it as an attribute of the package the first time, which would otherwise replace `render()` later.
import lpmtool.world.render as _render_module  # noqa: F401  (see above)
from lpmtool.errors import BadInput, did_you_mean
from lpmtool.observation import Observation
from lpmtool.paths import scenes_dir
from lpmtool.world.generate import DEFAULT_SEED, SCENE_COMPLEXITIES, generate_scenes, generate_spec
from lpmtool.world.ground_truth import MIN_VISIBLE_PIXELS, GroundTruth, TrueObject
from lpmtool.world.spec import ObjectSpec, SceneSpec, parse_spec, read_spec

__all__ = [
    "DEFAULT_SEED", "MIN_VISIBLE_PIXELS", "SCENE_COMPLEXITIES", "GroundTruth", "ObjectSpec", "SceneSpec",
    "TrueObject", "generate_scenes", "generate_spec", "get_ground_truth", "get_observation", "list_clutter_scenes",
    "list_scenes",
    "load_spec", "parse_spec", "render", "write_spec",
]


def list_scenes() -> list[str]:
    """Ids of the scene specs in `lpmtool.paths.scenes_dir()` (``sceneNN.json``), sorted."""
    return sorted(p.stem for p in scenes_dir().glob("scene*.json"))


def list_clutter_scenes() -> list[str]:
    """Ids of the committed clutter scenes: the piles ``clutterNN`` and the benchmark piles ``pile<seed>``
    (``scenes/piles/``, `lpmtool.world.clutter_sets`), sorted. They are not corpus scenes."""
    from lpmtool.world.clutter_sets import PILES_SUBDIR

    demo = sorted(p.stem for p in scenes_dir().glob("clutter*.json"))
    return demo + sorted(p.stem for p in (scenes_dir() / PILES_SUBDIR).glob("pile*.json"))


def _spec_path(scene: str) -> Path:
    from lpmtool.world.clutter_sets import PILE_PREFIX, PILES_SUBDIR

    if scene.startswith(PILE_PREFIX):
        return scenes_dir() / PILES_SUBDIR / f"{scene}.json"
    return scenes_dir() / f"{scene}.json"


def _listing(ids: list[str]) -> str:
    return f"{ids[0]}..{ids[-1]}" if len(ids) > 3 else ", ".join(ids) or "none"


def load_spec(scene: str | Path) -> SceneSpec:
    """A scene by id (``scene03``) or by path to a spec file; unknown ids are `BadInput` naming the known ones."""
    if isinstance(scene, Path) or str(scene).endswith(".json") or "/" in str(scene):
        return read_spec(scene)
    path = _spec_path(str(scene))
    if not path.exists():
        corpus, clutter = list_scenes(), list_clutter_scenes()
        piles = [s for s in clutter if not s.startswith("clutter")]
        demo = [s for s in clutter if s.startswith("clutter")]
        listing = _listing(corpus)
        if demo or piles:
            listing += "; clutter: " + ", ".join(_listing(ids) for ids in (demo, piles) if ids)
        raise BadInput(f"unknown scene {scene!r}{did_you_mean(str(scene), corpus + clutter)} (known: {listing})")
    return read_spec(path)


def _spec(scene: str | Path | SceneSpec) -> SceneSpec:
    return scene if isinstance(scene, SceneSpec) else load_spec(scene)


def get_observation(scene: str | Path | SceneSpec) -> Observation:
    """RGB (uint8), metric depth (float32, m) and camera of a scene; rendered once, then read from the cache."""
    from lpmtool.world.cache import cached_observation

    return cached_observation(_spec(scene))


def get_ground_truth(scene: str | Path | SceneSpec) -> GroundTruth:
    """The scene's instance mask and true object table (same render as `get_observation`)."""
    from lpmtool.world.cache import cached_ground_truth

    return cached_ground_truth(_spec(scene))


def render(spec: SceneSpec) -> tuple[Observation, GroundTruth]:
    """Settle and render `spec` without the cache."""
    return _render_module.render(spec)


def write_spec(spec: SceneSpec, directory: Path | None = None) -> Path:
    """Write `spec` as ``<directory>/<id>.json`` (default `scenes_dir()`) in canonical form, atomically (a
    crash leaves the old file or the new one, never half of one: `lpmtool.atomic`)."""
    from lpmtool.atomic import atomic_write_text

    out = Path(directory) if directory is not None else scenes_dir()
    out.mkdir(parents=True, exist_ok=True)
    return atomic_write_text(out / f"{spec.id}.json", spec.to_json())
