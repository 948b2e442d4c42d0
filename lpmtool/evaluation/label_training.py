"""Training data and training of the label MLP (``lpmtool perception train``).

Generated scenes (`lpmtool.world.generate_spec`, seeds from `TRAIN_SEED_BASE` on, far from the corpus scenes'
seeds; specs identical to a corpus arrangement are skipped) are rendered and segmented by the pipeline's own
segmentation; each candidate matched to a visible true object (pixel overlap) gives one crop with the object's
label (the YCB label, or the kind for gears, cubes, balls and cups: `label_of`). Ground truth is used only for these training labels.

Noise augmentation (`NOISE_AUGMENT`): every training scene is also segmented through the Kinect-like depth-noise
model, so the network sees the ragged masks and noisy sizes of a sensor's frame as well as the exact ones (on the
corpus under Kinect noise it was brittle without them: a soccer ball whose mask lost 6 % of its pixels at the rim
went from 0.97 to 0.09). The RealSense-like model is not in the default: segmentation of its noisier frames is not
bit-reproducible (Open3D's parallel RANSAC gives a slightly different table plane from run to run), and the
trained network must be. The held-out split is by object, so no object is tested on a noisy copy of one of its
training crops.

Occlusion augmentation (`OCCLUDED_FRACTION`, `occluded_view`): half of the crops also give a copy of their object
with one side of a straight edge hidden, as an object in front would, since partly hidden objects are where the
label network confuses the kinds.

Clutter piles (`DEFAULT_CLUTTER`, issue 25): besides the tidy generated scenes, settled piles of 10–25 objects
lying, leaning and touching (`lpmtool.world.clutter_sets.generate_pile`, the seeds of its training range
`TRAIN_SEEDS`, disjoint from the benchmark piles `BENCH_SEEDS` and from clutter01..05; training seed 0 takes
the documented training set, its first `TRAIN_COUNT` piles) go through the same extraction, so the network sees
objects in every orientation. A candidate whose matched object owns less than
`MIN_PURITY` of its pixels (two touching objects in one candidate) gives no crop: its label is not defined. A
pile takes ≈ 5 s of CPU to settle, so the settled specs are cached (`.cache/clutter_train/`, checked on read).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lpmtool.errors import BadInput
from lpmtool.evaluation.matching import MIN_VISIBLE, match_objects
from lpmtool.perception.label import (
    HEIGHT_SIZE,
    SHAPE_FEATURES,
    LabelClassifier,
    MissingLabelModel,
    StaleLabelModel,
    crops,
    default_model_path,
    height_maps,
    load_label_model,
    shape_features,
)
from lpmtool.perception.segmentation import segment
from lpmtool.symbols.vocabulary import label_of
from lpmtool.world_model import PerceivedObject, WorldModel

TRAIN_SEED_BASE = 100_000
DEFAULT_SCENES = 200
#: Depth-noise models each training scene also goes through (noise augmentation; see `training_crops`).
NOISE_AUGMENT: tuple[str, ...] = ("kinect",)
NOISE_SEED_BASE = 1_000
OBJECTS_RANGE = (8, 24)
#: Occlusion augmentation (`occluded_view`): this fraction of the crops also gets a copy of the object with part
#: of it hidden, keeping a fraction in `OCCLUDED_KEEP` of its pixels.
OCCLUDED_FRACTION = 0.5
OCCLUDED_KEEP = (0.4, 0.8)
#: An occluded copy keeps at least this many pixels (a smaller candidate is not labelled by anyone).
OCCLUDED_MIN_PIXELS = 40
#: Clutter piles in the training set by default: `clutter_sets.TRAIN_COUNT` (see the module docstring).
DEFAULT_CLUTTER = 60
#: A clutter candidate gives a crop only when its matched object owns this share of its pixels.
MIN_PURITY = 0.8


@dataclass
class TrainingSet:
    """The label network's examples, one row per crop (`training_crops`)."""

    crops: np.ndarray  # (N, 32, 32, 3) uint8
    shapes: np.ndarray  # (N, 3) float32 `shape_features`
    heights: np.ndarray  # (N, 16, 16) float32 `height_maps`
    labels: list[str]
    groups: np.ndarray  # (N,) the true object a crop shows (its clean and noisy crops share it)
    visible: np.ndarray  # (N,) the true object's visible pixels (how occluded it is)
    scenes: np.ndarray  # (N,) which training scene (0, 1, ...) the crop comes from
    occluded: np.ndarray  # (N,) bool: an occlusion-augmented copy (`occluded_view`), not a segmented candidate
    info: dict = field(default_factory=dict)

    def inputs(self, rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(crops, shapes, heights) of `rows` (all by default): what `LabelClassifier.fit` takes."""
        if rows is None:
            return self.crops, self.shapes, self.heights
        return self.crops[rows], self.shapes[rows], self.heights[rows]


def occluded_view(pixels: np.ndarray, width: int, rng: np.random.Generator,
                  keep: tuple[float, float] = OCCLUDED_KEEP) -> np.ndarray:
    """The rows of a candidate's flat `pixels` left visible when something in front hides part of it: the pixels
    on one side of a straight edge of random direction, a fraction drawn from `keep` of them.

    Partly hidden objects are where the label network errs (on a validation set, every cube and cup mistaken
    for another kind had fewer than 60 % of a well-visible one's pixels), and the generated scenes have few of
    them; an occluder's silhouette is, at the scale of the object, close to a straight edge."""
    rows, cols = np.divmod(pixels, width)
    angle = rng.uniform(0, 2 * np.pi)
    along = rows * np.sin(angle) + cols * np.cos(angle)
    cut = np.quantile(along, rng.uniform(*keep))
    return np.flatnonzero(along <= cut)


def _candidates_world_model(observation) -> tuple[WorldModel, dict[str, np.ndarray]]:
    """The segmentation's candidates as a world model (for matching), and each one's table-frame points."""
    seg = segment(observation)
    objs = [PerceivedObject(id=c.id, pixels=c.pixels, points=c.points) for c in seg.candidates]
    local = {c.id: c.local for c in seg.candidates}
    return WorldModel(scene_id=observation.scene_id, objects=objs, configuration=[], candidates=len(objs)), local


def _corpus_arrangements() -> set[tuple]:
    from lpmtool import world

    out = set()
    try:
        for sid in world.list_scenes():
            spec = world.load_spec(sid)
            out.add(tuple((o.kind, round(o.x, 3), round(o.y, 3)) for o in spec.objects))
    except Exception:  # noqa: BLE001 - no corpus scenes yet: nothing to avoid
        pass
    return out


def _render(spec):
    # the function, not the submodule of the same name (importing it rebinds `lpmtool.world.render`)
    from lpmtool.world.render import render

    return render(spec)


def spec_is_clutter(spec) -> bool:
    """A settled pile (objects with a stored orientation) rather than a tidy upright scene."""
    return any(o.orientation is not None for o in spec.objects)


def _purity(world_model, ground_truth) -> dict[str, float]:
    """Candidate id -> the share of its pixels owned by its majority true object."""
    mask = np.asarray(ground_truth.instance_mask).ravel()
    out = {}
    for o in world_model.objects:
        counts = np.bincount(mask[o.pixels] + 1)
        out[o.id] = float(counts[1:].max() / counts.sum()) if len(counts) > 1 else 0.0
    return out


def clutter_training_spec(seed: int):
    """The settled training pile of `seed` (`clutter_sets.generate_pile`), from the cache when it is there.

    Settling takes seconds of physics per pile; the spec is deterministic per `seed`, so it is
    cached as JSON under `.cache/clutter_train/` with what made it, checked on read (a bad entry is regenerated
    once, with a note)."""
    import json

    from lpmtool import paths
    from lpmtool.atomic import atomic_write_text
    from lpmtool.world.clutter_sets import generate_pile, pile_set, pile_size
    from lpmtool.world.spec import parse_spec

    if pile_set(seed) != "train":
        raise BadInput(f"pile seed {seed} is not in the training range of lpmtool.world.clutter_sets")
    path = paths.cache_dir() / "clutter_train" / f"pile{seed}.json"
    made_by = {"generator": "clutter_sets.generate_pile", "n_objects": pile_size(seed), "seed": seed,
               "version": CLUTTER_CACHE_VERSION}
    if path.exists():
        try:
            blob = json.loads(path.read_text())
            if blob.get("made_by") == made_by:
                return parse_spec(blob["spec"], str(path))
        except (ValueError, KeyError, TypeError) as exc:
            print(f"lpmtool: note: {path}: unreadable cached pile ({exc}); generating it again", file=sys.stderr)
    spec = generate_pile(seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps({"made_by": made_by, "spec": spec.to_dict()}))
    return spec


def clutter_training_seeds(count: int, seed: int = 0) -> list[int]:
    """The `count` training pile seeds of training seed `seed`: ``TRAIN_SEEDS[count * seed:count * (seed + 1)]``
    (seed 0: the documented training set when `count` is `TRAIN_COUNT`)."""
    from lpmtool.world.clutter_sets import TRAIN_SEEDS

    seeds = list(TRAIN_SEEDS[count * seed:count * (seed + 1)])
    if len(seeds) < count:
        raise BadInput(f"{count} training piles for training seed {seed} run past the training pile range "
                       f"{TRAIN_SEEDS[0]}..{TRAIN_SEEDS[-1]}")
    return seeds


#: Bump when `generate_clutter_spec` changes what it makes (cached training piles are then regenerated).
CLUTTER_CACHE_VERSION = 1


def training_crops(n_scenes: int = DEFAULT_SCENES, seed: int = 0, progress: bool = False,
                   noise: tuple[str, ...] = NOISE_AUGMENT, seed_base: int = TRAIN_SEED_BASE,
                   occluded: float = OCCLUDED_FRACTION, clutter: int = 0) -> TrainingSet:
    """The crops (with their size features, height maps and labels) of `n_scenes` generated scenes, from scene
    seed `seed_base` + 1000 `seed` on; deterministic per (`seed_base`, `seed`). A validation set is the same
    extraction from another `seed_base`.

    Each scene is segmented as rendered and, for every model in `noise`, once more through that depth-noise model
    (`lpmtool.world.noise`, its seed fixed by the training seed and the scene): the crops of a noisy frame have
    the ragged masks and the shapes the noisy points a sensor gives, and the network learns from both (the RGB is
    the same). ``groups[i]`` numbers the true object a crop shows (its clean and noisy crops share it), so a
    held-out split by group never tests an object on a noisy copy of a training crop.

    Occlusion augmentation: a fraction `occluded` of the crops of each frame also gives a partly hidden copy of
    its object (`occluded_view`; its crop, height map and size from the visible part only, as segmentation would
    give them), drawn from a generator seeded by the scene; ``occluded=0`` for the segmented candidates only
    (a validation set).

    `clutter` settled piles (`clutter_training_spec`; the training seeds ``TRAIN_SEEDS[clutter * seed:]``) follow
    the tidy scenes, through the same extraction; their impure candidates give no crop (`MIN_PURITY`)."""
    from lpmtool import world
    from lpmtool.world.noise import check_noise_model

    for name in noise:
        check_noise_model(name)
    rng = np.random.default_rng(seed)
    avoid = _corpus_arrangements()
    collector = _CropCollector(seed, seed_base, noise, occluded, progress)
    used = 0
    k = 0
    while used < n_scenes:
        n_obj = int(rng.integers(OBJECTS_RANGE[0], OBJECTS_RANGE[1] + 1))
        spec = world.generate_spec(n_obj, seed=seed_base + 1000 * seed + k)
        k += 1
        if tuple((o.kind, round(o.x, 3), round(o.y, 3)) for o in spec.objects) in avoid:
            continue
        collector.extract(spec, used)
        used += 1
        collector.note(used, n_scenes, "training scenes")
    pile_seeds = clutter_training_seeds(clutter, seed)
    for j, pile_seed in enumerate(pile_seeds):
        collector.extract(clutter_training_spec(pile_seed), used + j)
        collector.note(j + 1, clutter, "training piles")
    if progress and sys.stderr.isatty():
        print(file=sys.stderr)
    info = {"scenes": n_scenes, "clutter_piles": clutter,
            "clutter_seeds": [pile_seeds[0], pile_seeds[-1]] if clutter else [], "seed": seed, "seed_base": seed_base}
    return collector.finish(info)


class _CropCollector:
    """`training_crops`' extraction: each scene's frames (clean and through each noise model) segmented, their
    matched candidates' crops, size features, height maps and labels gathered (with the occluded copies), and
    the `TrainingSet` they make (`finish`)."""

    def __init__(self, seed: int, seed_base: int, noise: tuple[str, ...], occluded: float, progress: bool) -> None:
        self.seed, self.seed_base, self.noise, self.occluded, self.progress = seed, seed_base, noise, occluded, progress
        self.all_crops: list[np.ndarray] = []
        self.all_shapes: list[np.ndarray] = []
        self.all_heights: list[np.ndarray] = []
        self.labels: list[str] = []
        self.groups: list[int] = []
        self.visible: list[int] = []
        self.scene_of: list[int] = []
        self.hidden: list[bool] = []
        self.per_condition: dict[str, int] = {}
        self.object_index: dict[tuple[int, str], int] = {}
        self.started = time.perf_counter()

    def extract(self, spec, index: int) -> None:
        from lpmtool.world.noise import apply_noise

        seed = self.seed
        rendered, gt = _render(spec)
        truth = {t.id: t for t in gt.objects}
        frames = [("none", rendered)] + [(name, apply_noise(rendered, name, NOISE_SEED_BASE + 1000 * seed + index))
                                         for name in self.noise]
        occlusion_rng = np.random.default_rng((self.seed_base, seed, index))
        for condition, obs in frames:
            wm, local = _candidates_world_model(obs)
            matches = match_objects(wm, gt)
            pure = _purity(wm, gt) if spec_is_clutter(spec) else {}
            keep = [(o.pixels, local[o.id], truth[matches[o.id]], False) for o in wm.objects if o.id in matches
                    and truth[matches[o.id]].visible_pixels >= MIN_VISIBLE and pure.get(o.id, 1.0) >= MIN_PURITY]
            width = obs.rgb.shape[1]
            for pixels, pts, t, _ in list(keep):
                if self.occluded and occlusion_rng.random() < self.occluded:
                    rows = occluded_view(pixels, width, occlusion_rng)
                    if len(rows) >= OCCLUDED_MIN_PIXELS:
                        keep.append((pixels[rows], pts[rows], t, True))
            if keep:
                self.all_crops.append(crops(obs.rgb, [k[0] for k in keep]))
                self.all_shapes.append(shape_features([k[1] for k in keep]))
                self.all_heights.append(height_maps(width, [k[0] for k in keep], [k[1] for k in keep]))
                self.labels.extend(label_of(t.label, t.kind) for _, _, t, _ in keep)
                self.visible.extend(t.visible_pixels for _, _, t, _ in keep)
                self.hidden.extend(k[3] for k in keep)
                self.scene_of.extend([index] * len(keep))
                self.groups.extend(self.object_index.setdefault((index, t.id), len(self.object_index))
                                   for _, _, t, _ in keep)
            key = f"clutter:{condition}" if spec_is_clutter(spec) else condition
            self.per_condition[key] = self.per_condition.get(key, 0) + len(keep)

    def note(self, done: int, total: int, what: str) -> None:
        if not self.progress:  # one line rewritten on a terminal; off one (a log), a line every 10 scenes
            return
        line = f"rendered {done}/{total} {what}, {len(self.labels)} crops"
        if sys.stderr.isatty():
            print(f"\r{line}", end="", file=sys.stderr)
        elif done % 10 == 0 or done == total:
            print(f"lpmtool: {line}", file=sys.stderr, flush=True)

    def finish(self, info: dict) -> TrainingSet:
        labels, hidden = self.labels, self.hidden
        x = np.concatenate(self.all_crops) if self.all_crops else np.zeros((0, 32, 32, 3), np.uint8)
        shapes = np.concatenate(self.all_shapes) if self.all_shapes else np.zeros((0, SHAPE_FEATURES), np.float32)
        heights = (np.concatenate(self.all_heights) if self.all_heights
                   else np.zeros((0, HEIGHT_SIZE, HEIGHT_SIZE), np.float32))
        info = {**info, "crops": len(labels), "noise_augment": list(self.noise),
                "crops_per_condition": self.per_condition, "occluded_fraction": self.occluded,
                "occluded_crops": int(sum(hidden)), "render_s": time.perf_counter() - self.started,
                "class_counts": {c: labels.count(c) for c in sorted(set(labels))}}
        return TrainingSet(x, shapes, heights, labels, np.asarray(self.groups, dtype=np.int64),
                           np.asarray(self.visible, dtype=np.int64), np.asarray(self.scene_of, dtype=np.int64),
                           np.asarray(hidden, dtype=bool), info)


def train_label_model(path: Path | None = None, seed: int = 0, n_scenes: int = DEFAULT_SCENES,
                      progress: bool = True, classifier_params: dict | None = None,
                      noise: tuple[str, ...] = NOISE_AUGMENT, clutter: int = DEFAULT_CLUTTER
                      ) -> tuple[LabelClassifier, dict]:
    """Render, extract, fit (deterministic per `seed`), hold out 20% of the objects to report accuracy, refit on
    all, save.

    `classifier_params` go to `LabelClassifier` (tests use a tiny network; the default is the paper's); `noise`:
    the depth-noise models of the augmentation (`training_crops`; ``()`` for exact renders only); `clutter`: how
    many settled training piles join the tidy scenes."""
    extra = dict(classifier_params or {})
    data = training_crops(n_scenes, seed, progress=progress, noise=tuple(noise), clutter=clutter)
    y, groups, info = data.labels, data.groups, data.info
    if len(y) == 0:
        from lpmtool.errors import WorkFailed

        raise WorkFailed("no training crops: segmentation found no object in the training scenes")
    n_groups = int(groups.max()) + 1
    held_groups = np.random.default_rng(seed).permutation(n_groups)[int(0.8 * n_groups):]
    is_held = np.isin(groups, held_groups)
    tr, te = np.flatnonzero(~is_held), np.flatnonzero(is_held)
    y_arr = np.asarray(y)
    if progress:
        print(f"fitting the label network on {len(tr)} crops, checking on {len(te)} held out...",
              file=sys.stderr)
    x, sh, hm = data.inputs(tr)
    held = LabelClassifier(random_state=seed, **extra).fit(x, list(y_arr[tr]), shapes=sh, heights=hm)
    from lpmtool.perception.label import CLASSES

    pred = (np.array([CLASSES[i] for i in held.predict_proba(*data.inputs(te)).argmax(1)]) if len(te)
            else np.array([]))
    info["heldout_accuracy"] = float((pred == y_arr[te]).mean()) if len(te) else None
    info["heldout_crops"] = int(len(te))
    if progress:
        acc = info["heldout_accuracy"]
        print(f"held-out accuracy {'n/a' if acc is None else f'{acc:.3f}'}; refitting on all {len(y)} crops...",
              file=sys.stderr)
    model = LabelClassifier(random_state=seed, **extra)
    model.metadata = {"training": info}
    x, sh, hm = data.inputs()
    model.fit(x, y, shapes=sh, heights=hm)
    info["fit_s"] = model.metadata["fit_s"]
    path = Path(path) if path is not None else default_model_path()
    model.save(path)
    info["path"] = str(path)
    return model, info


def load_or_train(path: Path | None = None) -> LabelClassifier:
    """The saved label model; trained (and saved) first when the file is missing or stale, saying so on stderr.

    The one place a missing label model gets trained: perception itself only loads (`load_label_model`)."""
    path = Path(path) if path is not None else default_model_path()
    try:
        return load_label_model(path)
    except MissingLabelModel:
        print(f"lpmtool: no label model at {path}; training it now (`lpmtool perception train`)...", file=sys.stderr)
    except StaleLabelModel as exc:
        print(f"lpmtool: {exc}: training it now...", file=sys.stderr)
    model, _ = train_label_model(path=path)
    return model
