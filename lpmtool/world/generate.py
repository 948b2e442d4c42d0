"""Generate cluttered scene specs: any size from 5 to 400 objects, deterministic per seed.

A scene mixes YCB objects (35–50 %, distinct classes while there are enough) with gears, blocks, balls and
cups, and always holds distractors that make spatial words necessary: two objects of the same kind and colour
(e.g. two blue gears) and a third object of that colour but another kind. A gear and a cup never share a colour
(perception could not tell them apart). Objects are placed by rejection sampling, mostly next to an already
placed object (clutter) but never closer than `GAP` (so point-cloud clustering can separate them), then the scene
is rendered and every object that settles badly or shows fewer than `TARGET_VISIBLE_PIXELS` is placed again;
after `MAX_ROUNDS` an object still hidden is marked ``occluded`` in the spec.
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from dataclasses import replace

import numpy as np

from lpmtool.errors import BadInput, WorkFailed
from lpmtool.symbols.vocabulary import COLORS
from lpmtool.world.catalogue import catalogue
from lpmtool.world.ground_truth import MIN_VISIBLE_PIXELS
from lpmtool.world.spec import ObjectSpec, SceneSpec, parse_spec, polygons_overlap

DEFAULT_SEED = 2017
#: World complexities of the 10 committed scenes: Table 1's 15, 16, 17, 18 and 20, twice each.
SCENE_COMPLEXITIES = (15, 16, 17, 18, 20, 15, 16, 17, 18, 20)
MIN_OBJECTS, MAX_OBJECTS = 5, 400  # past 100 objects the camera's frame grows with the table (`render`)
GAP = 0.015  # m between footprints
EDGE_MARGIN = 0.02  # m between a footprint and the table edge
AREA_PER_OBJECT = 0.028  # m² of table per object beyond the reference table (0.7 m² holds 25)
TARGET_VISIBLE_PIXELS = 2 * MIN_VISIBLE_PIXELS  # up to 20 objects; bigger tables are seen from further away
LARGE_SCENE_TARGET_PIXELS = MIN_VISIBLE_PIXELS + 30
MAX_ROUNDS = 25
MAX_SETTLE_SHIFT = 0.01  # m an object may move while settling before it is placed again
GENERIC_WEIGHTS = {"gear": 0.3, "cube": 0.35, "ball": 0.15, "cup": 0.2}
_TRIES = 600


def table_for(n_objects: int) -> tuple[float, float]:
    """The table for `n_objects`: 0.7 × 1.0 m up to 20 objects, then growing with the object count."""
    base_x, base_y = catalogue().table["size"]
    scale = math.sqrt(max(1.0, n_objects * AREA_PER_OBJECT / (base_x * base_y)))
    return (round(base_x * scale, 2), round(base_y * scale, 2))


def composition(n_objects: int, rng: np.random.Generator) -> list[tuple[str, str]]:
    """(kind, colour) of each object, in random order."""
    cat = catalogue()
    ycb = [k.name for k in cat.kinds.values() if k.is_ycb]
    n_ycb = int(np.clip(round(n_objects * rng.uniform(0.35, 0.5)), 1, n_objects - 3))
    picks = list(rng.permutation(len(ycb))[: min(n_ycb, len(ycb))])
    picks += list(rng.integers(0, len(ycb), n_ycb - len(picks)))
    objects = [(ycb[i], cat.kind(ycb[i]).default_color) for i in picks]

    generic = list(GENERIC_WEIGHTS)
    weights = np.array(list(GENERIC_WEIGHTS.values()))
    pair_kind = str(rng.choice(["gear", "cube"]))
    pair_color = str(rng.choice(COLORS))
    other_kind = str(rng.choice([k for k in generic if k != pair_kind]))
    chosen = [(pair_kind, pair_color), (pair_kind, pair_color), (other_kind, pair_color)]
    while len(objects) + len(chosen) < n_objects:
        chosen.append((str(rng.choice(generic, p=weights / weights.sum())), str(rng.choice(COLORS))))
    objects += _fix_gear_cup_colours(chosen, rng)
    order = rng.permutation(len(objects))
    return [objects[i] for i in order]


def _fix_gear_cup_colours(objects: list[tuple[str, str]], rng: np.random.Generator) -> list[tuple[str, str]]:
    gear_colours = {c for k, c in objects if k == "gear"}
    free = [c for c in COLORS if c not in gear_colours]
    out = []
    for kind, color in objects:
        if kind == "cup" and color in gear_colours:
            if free:
                color = str(rng.choice(free))
            else:
                kind = "ball"
        out.append((kind, color))
    return out


def _radius(obj: ObjectSpec) -> float:
    sx, sy, _ = obj.size
    return 0.5 * math.hypot(sx, sy) if obj.kind_entry.shape == "box" or abs(sx - sy) > 1e-9 else 0.5 * sx


class _Placer:
    """Rejection sampling of non-overlapping footprints on the table, biased towards clutter."""

    def __init__(self, table: tuple[float, float], rng: np.random.Generator) -> None:
        self.half = np.array(table) / 2 - EDGE_MARGIN
        self.rng = rng
        self.placed: dict[int, ObjectSpec] = {}
        self._cache: dict[tuple[int, ObjectSpec], tuple[np.ndarray, float]] = {}

    def fits(self, obj: ObjectSpec, ignore: int | None = None) -> bool:
        fp = obj.footprint()
        if np.any(np.abs(fp) > self.half):
            return False
        grown = obj.footprint(GAP / 2)
        centre = np.array([obj.x, obj.y])
        reach = float(np.max(np.linalg.norm(grown - centre, axis=1)))
        for i, other in self.placed.items():
            if i == ignore:
                continue
            other_grown, other_reach = self._grown(i, other)
            if np.hypot(other.x - obj.x, other.y - obj.y) > reach + other_reach:
                continue  # bounding circles apart: cannot overlap (saves the polygon test)
            if polygons_overlap(grown, other_grown):
                return False
        return True

    def _grown(self, index: int, obj: ObjectSpec) -> tuple[np.ndarray, float]:
        key = (index, obj)
        if key not in self._cache:
            grown = obj.footprint(GAP / 2)
            self._cache[key] = (grown, float(np.max(np.linalg.norm(grown - [obj.x, obj.y], axis=1))))
        return self._cache[key]

    def place(self, index: int, obj: ObjectSpec, clutter: float = 0.65) -> ObjectSpec:
        """Put `obj` down somewhere free; with probability `clutter` next to an already placed object."""
        rng = self.rng
        for _ in range(_TRIES):
            yaw = float(rng.uniform(0, 2 * math.pi))
            if self.placed and rng.random() < clutter:  # next to a placed object: clutter
                anchor = list(self.placed.values())[int(rng.integers(len(self.placed)))]
                probe = ObjectSpec(obj.id, obj.kind, obj.color, 0, 0, yaw, obj.scale)
                dist = _radius(anchor) + _radius(probe) * 0.8 + GAP + float(rng.uniform(0, 0.04))
                theta = float(rng.uniform(0, 2 * math.pi))
                x, y = anchor.x + dist * math.cos(theta), anchor.y + dist * math.sin(theta)
            else:
                x, y = (float(v) for v in rng.uniform(-self.half, self.half))
            candidate = ObjectSpec(obj.id, obj.kind, obj.color, round(x, 4), round(y, 4), round(yaw, 4),
                                   obj.scale)
            if self.fits(candidate, ignore=index):
                self.placed[index] = candidate
                return candidate
        raise WorkFailed(f"could not place {obj.kind} on a {self.half * 2 + 2 * EDGE_MARGIN} m table "
                         f"after {_TRIES} tries (too many objects for the table)")


def generate_spec(n_objects: int, seed: int, scene_id: str | None = None, check_visibility: bool = True,
                  ) -> SceneSpec:
    """A cluttered scene of `n_objects` (5–400), the same for the same seed.

    With `check_visibility` (default) the scene is rendered and objects that are hidden or settle badly are
    placed again, so the result depends on the renderer too; it is still bit-for-bit reproducible.
    """
    if not MIN_OBJECTS <= n_objects <= MAX_OBJECTS:
        raise BadInput(f"a scene holds {MIN_OBJECTS} to {MAX_OBJECTS} objects, not {n_objects}")
    if seed < 0:
        raise BadInput(f"seed must be non-negative, got {seed}")
    rng = np.random.default_rng(seed)
    cat = catalogue()
    table = table_for(n_objects)
    kinds = composition(n_objects, rng)
    protos = []
    for i, (kind, color) in enumerate(kinds):
        lo, hi = cat.kind(kind).scale_range
        scale = round(float(rng.uniform(lo, hi)), 3) if hi > lo else 1.0
        protos.append(ObjectSpec(f"o{i + 1}", kind, color, 0.0, 0.0, 0.0, scale))
    placer = _Placer(table, rng)
    # Big footprints first: they are the hard ones to fit; ids stay in the random order of `kinds`.
    for i in sorted(range(n_objects), key=lambda i: -float(np.prod(protos[i].size[:2]))):
        placer.place(i, protos[i])
    scene_id = scene_id or f"gen{n_objects}-s{seed}"
    description = _describe(kinds)
    spec = SceneSpec(id=scene_id, table_size=table, objects=tuple(placer.placed[i] for i in range(n_objects)),
                     seed=seed, description=description)
    if check_visibility:
        spec = _make_visible(spec, placer)
    return parse_spec(spec.to_dict(), scene_id)  # the generator's output obeys its own schema


def _make_visible(spec: SceneSpec, placer: _Placer) -> SceneSpec:
    from lpmtool.world.render import render

    objects = list(spec.objects)
    large = len(objects) > 20
    target = LARGE_SCENE_TARGET_PIXELS if large else TARGET_VISIBLE_PIXELS
    bad: list[int] = []
    for _ in range(MAX_ROUNDS):
        _, truth = render(spec.with_objects(objects))
        bad = [i for i, (o, t) in enumerate(zip(objects, truth.objects, strict=True))
               if t.visible_pixels < target or _moved(o, t.position)]
        if not bad:
            return spec.with_objects(objects)
        for i in bad:
            del placer.placed[i]
        for i in bad:  # in big scenes hidden objects go mostly to open space, away from tall neighbours
            objects[i] = placer.place(i, objects[i], clutter=0.3 if large else 0.65)
    _, truth = render(spec.with_objects(objects))
    objects = [ObjectSpec(o.id, o.kind, o.color, o.x, o.y, o.yaw, o.scale, occluded=t.occluded)
               for o, t in zip(objects, truth.objects, strict=True)]
    return spec.with_objects(objects)


def _moved(obj: ObjectSpec, position: tuple[float, float, float]) -> bool:
    return math.hypot(position[0] - obj.x, position[1] - obj.y) > MAX_SETTLE_SHIFT


def _describe(kinds: list[tuple[str, str]]) -> str:
    counts = Counter(k if catalogue().kind(k).is_ycb else f"{c} {k}" for k, c in kinds)
    return ", ".join(f"{n} {name}" if n > 1 else name for name, n in sorted(counts.items()))


def generate_scenes(seed: int = DEFAULT_SEED) -> list[SceneSpec]:
    """The 10 arrangements ``scene01``..``scene10`` (complexities `SCENE_COMPLEXITIES`)."""
    return [generate_spec(n, seed * 100 + i, scene_id=f"scene{i:02d}")
            for i, n in enumerate(SCENE_COMPLEXITIES, start=1)]


# -- clutter: piles settled by physics (`lpmtool scenes generate --clutter`) ---------------------------------------

#: World complexities of the committed clutter scenes clutter01..clutter05
CLUTTER_COMPLEXITIES = (15, 16, 17, 18, 20)
CLUTTER_SEED = 4242
DROP_SETTLE_STEPS = 960  # 4 s of 1/240 s: objects dropped from up to ~0.5 m come to rest
PILE_SPREAD = 0.07  # m: standard deviation of the drop points around a pile's centre
CLUTTER_ROUNDS = 6  # re-drops of objects that fell off the table or stay hidden
CLUTTER_OFF_ROUNDS = 6  # further re-drops of objects still off the table after those (hidden ones are marked)


def _random_quaternion(rng: np.random.Generator) -> tuple[float, float, float, float]:
    """Uniform over rotations (Shoemake)."""
    u1, u2, u3 = rng.random(3)
    a, b = math.sqrt(1 - u1), math.sqrt(u1)
    return (a * math.sin(2 * math.pi * u2), a * math.cos(2 * math.pi * u2), b * math.sin(2 * math.pi * u3),
            b * math.cos(2 * math.pi * u3))


def _settle_piles(spec: SceneSpec) -> list[tuple[np.ndarray, tuple[float, float, float, float]]]:
    """Drop the spec's objects from their (z, orientation) and let physics settle them: the resting poses."""
    from lpmtool.world.render import _Scene

    with _Scene(spec) as scene:
        for _ in range(DROP_SETTLE_STEPS):
            scene.pb.stepSimulation(physicsClientId=scene.client)
        return scene.poses()


def _drop(obj: ObjectSpec, x: float, y: float, z: float, rng: np.random.Generator) -> ObjectSpec:
    return ObjectSpec(obj.id, obj.kind, obj.color, round(x, 4), round(y, 4), 0.0, obj.scale,
                      z=round(z, 4), orientation=_random_quaternion(rng))


def generate_clutter_spec(n_objects: int, seed: int, scene_id: str | None = None) -> SceneSpec:
    """A clutter scene: `n_objects` (the generator's usual mix) dropped in random orientations onto 2–3 piles
    and settled by PyBullet, so that objects lie on their sides, lean, touch and stack where the physics allows.

    The spec stores every object's settled pose (``z`` and ``orientation``; touching is allowed between
    settled objects). Objects that fall off the table, or show fewer than `TARGET_VISIBLE_PIXELS` in the
    render, are dropped again elsewhere (up to `CLUTTER_ROUNDS` times; still hidden ones are marked
    ``occluded``). Deterministic per seed.
    """
    from lpmtool.world.render import render

    if not MIN_OBJECTS <= n_objects <= 25:
        raise BadInput(f"a clutter scene holds {MIN_OBJECTS} to 25 objects, not {n_objects}")
    rng = np.random.default_rng(seed)
    cat = catalogue()
    table = table_for(n_objects)
    half = np.array(table) / 2
    kinds = composition(n_objects, rng)
    n_piles = int(rng.integers(2, 4))
    piles = rng.uniform(-(half - 0.17), half - 0.17, size=(n_piles, 2))
    objects: list[ObjectSpec] = []
    height: dict[int, float] = defaultdict(float)
    for i, (kind, color) in enumerate(kinds):
        lo, hi = cat.kind(kind).scale_range
        scale = round(float(rng.uniform(lo, hi)), 3) if hi > lo else 1.0
        proto = ObjectSpec(f"o{i + 1}", kind, color, 0.0, 0.0, 0.0, scale)
        pile = int(rng.integers(n_piles))
        x, y = np.clip(piles[pile] + rng.normal(0, PILE_SPREAD, 2), -(half - 0.06), half - 0.06)
        reach = 0.5 * float(np.linalg.norm(proto.size))
        height[pile] += reach  # objects of a pile fall one above the other, never starting inside each other
        objects.append(_drop(proto, float(x), float(y), height[pile] + 0.01, rng))
        height[pile] += reach + 0.01
    scene_id = scene_id or f"clutter{n_objects}-s{seed}"
    spec = SceneSpec(id=scene_id, table_size=table, objects=tuple(objects), seed=seed,
                     description="clutter: " + _describe(kinds))
    target = TARGET_VISIBLE_PIXELS
    for round_ in range(CLUTTER_ROUNDS + CLUTTER_OFF_ROUNDS + 1):
        settled = _settled(spec, _settle_piles(spec))
        _, truth = render(settled)
        poses = [(np.asarray(t.position), t.orientation) for t in truth.objects]
        settled = _settled(settled, poses)  # what the render's own settling made of it (the stored pose)
        off = [i for i, (p, _) in enumerate(poses) if p[2] < 0 or np.any(np.abs(p[:2]) > half - 0.01)]
        hidden = [i for i, t in enumerate(truth.objects) if t.visible_pixels < target]
        if round_ >= CLUTTER_ROUNDS and not off:  # still hidden after the rounds: marked, never invented
            objects = [replace(o, occluded=t.visible_pixels < MIN_VISIBLE_PIXELS)
                       for o, t in zip(settled.objects, truth.objects, strict=True)]
            return parse_spec(settled.with_objects(objects).to_dict(), scene_id)
        redo = sorted(set(off) | set(hidden)) if round_ < CLUTTER_ROUNDS else off
        if not redo:
            return parse_spec(settled.to_dict(), scene_id)
        objects = list(settled.objects)
        # dropped again on open table, from a little above the piles (after the rounds, off-table ones only,
        # nearer the centre)
        margin = 0.08 if round_ < CLUTTER_ROUNDS else 0.15
        for i in redo:
            x, y = rng.uniform(-(half - margin), half - margin)
            objects[i] = _drop(objects[i], float(x), float(y), 0.12, rng)
        spec = settled.with_objects(objects)
    raise WorkFailed(f"{scene_id}: objects {[objects[i].id for i in off]} keep falling off the table "
                     f"after {CLUTTER_ROUNDS + CLUTTER_OFF_ROUNDS} drops")


def _settled(spec: SceneSpec, poses) -> SceneSpec:
    objects = []
    for o, (pos, quat) in zip(spec.objects, poses, strict=True):
        objects.append(replace(o, x=round(float(pos[0]), 4), y=round(float(pos[1]), 4),
                               z=round(max(float(pos[2]), 0.001), 5),
                               orientation=tuple(round(float(q), 6) for q in quat)))
    return spec.with_objects(objects)


def generate_clutter_scenes(seed: int = CLUTTER_SEED) -> list[SceneSpec]:
    """The clutter arrangements ``clutter01``.. (complexities `CLUTTER_COMPLEXITIES`)."""
    return [generate_clutter_spec(n, seed * 100 + i, scene_id=f"clutter{i:02d}")
            for i, n in enumerate(CLUTTER_COMPLEXITIES, start=1)]
