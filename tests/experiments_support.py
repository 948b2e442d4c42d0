"""Small fakes of the other areas for the experiments' tests: same methods as the contracts, tiny and fast.

A fake world has a few scenes of coloured balls/cubes/gears; instructions are "pick up the <colour> <noun>"
parsed by the real grammar; the fake LPM is a nearest-neighbour memoriser over words (so accuracy grows with the
training fraction); the fake pipeline "perceives" objects by colour; the fake SG model learns which colour word
picks which object colour from its examples. Everything is deterministic.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from lpmtool.language import parse, phrase_tree
from lpmtool.world_model import PerceivedObject, WorldModel

GEOMETRY = {"ball": "sphere", "cube": "cuboid", "gear": "cylinder"}
COLORS = ("red", "green", "blue", "yellow", "white", "orange")


@dataclass
class FakeObject:
    id: str
    kind: str
    color: str


@dataclass
class FakeTruth:
    objects: list[FakeObject]


@dataclass
class FakeSpec:
    id: str
    objects: list[FakeObject]


@dataclass
class FakeObservation:
    scene_id: str
    objects: list[FakeObject]


@dataclass
class FakeInstruction:
    id: str
    scene: str
    text: str
    phrases: Any
    perceptual: dict[str, list[str]]
    task: dict[str, list[str]]
    root_perceptual: list[str] = field(default_factory=list)


def make_scene(scene: str, n: int, offset: int = 0) -> list[FakeObject]:
    kinds = list(GEOMETRY)
    return [FakeObject(f"o{i + 1}", kinds[(i + offset) % 3], COLORS[(i + 2 * offset) % len(COLORS)])
            for i in range(n)]


def make_instructions(scenes: dict[str, list[FakeObject]]) -> list[FakeInstruction]:
    out = []
    for scene, objects in scenes.items():
        for k, obj in enumerate(objects):
            text = f"pick up the {obj.color} {obj.kind}"
            phrases = phrase_tree(parse(text))
            root = [f"cd:{obj.color}", f"gd:{GEOMETRY[obj.kind]}"]
            task = {a: [] for a in phrases.addresses()}
            task["/"] = [f"constraint:pick({obj.id})"]
            task["/0/2"] = [f"object:{obj.id}"]
            perceptual = {a: [] for a in phrases.addresses()}
            perceptual["/"] = list(root)
            out.append(FakeInstruction(f"{scene}-{k + 1:02d}", scene, text, phrases, perceptual, task, root))
    return out


class FakeLPM:
    """Each word means the root symbols common to every training instruction holding it; unseen words mean
    nothing (so accuracy grows with the training fraction)."""

    def __init__(self, random_state: int = 0) -> None:
        self.random_state = random_state

    def fit(self, instructions: list[Any]) -> FakeLPM:
        import multiprocessing
        import os

        busy = float(os.environ.get("LPMTOOL_FAKE_WORKER_FIT_S", "0"))  # a long fit, in worker processes only
        if busy and multiprocessing.parent_process() is not None:  # (tests/test_eval_interrupts.py)
            time.sleep(busy)
        self.meaning_: dict[str, set[str]] = {}
        for i in instructions:
            for w in i.phrases.text.split():
                roots = set(i.root_perceptual)
                self.meaning_[w] = self.meaning_[w] & roots if w in self.meaning_ else roots
        return self

    def predict(self, phrases: Any) -> list[str]:
        out: set[str] = set()
        for w in phrases.text.split():
            out |= self.meaning_.get(w, set())
        return sorted(out)


class FakeLPMFactory:
    def __call__(self, seed: int) -> FakeLPM:
        return FakeLPM(random_state=seed)


@dataclass
class FakeGrounding:
    """What the SG model's `Grounding` holds: root constraints, groundings per node, timings, space size."""

    constraints: list[str]
    nodes: dict[str, list[str]]
    timings: dict[str, Any]
    space_size: int = 0


class FakeSG:
    """Learns colour-word -> object colour from examples; grounds to the first matching object (id order)."""

    def __init__(self, random_state: int = 0) -> None:
        self.random_state = random_state

    def fit(self, examples: list[tuple]) -> FakeSG:
        self.colors_: dict[str, str] = {}
        for phrases, wm, nodes in examples:
            for c in nodes["/"]:
                oid = c[len("constraint:pick("):-1]
                color = wm.object(oid).get("color")
                for w in phrases.text.split():
                    if w in COLORS:
                        self.colors_[w] = color
        return self

    def ground(self, phrases: Any, world_model: WorldModel, *, beam_width: int | None = None) -> FakeGrounding:
        start = time.perf_counter()
        words = phrases.text.split()
        want = next((self.colors_.get(w) for w in words if w in self.colors_), None)
        noun = words[-1]
        hits = [o.id for o in world_model.objects
                if o.get("color") == want and o.get("geometry") in (None, GEOMETRY.get(noun))]
        for _ in world_model.objects:  # cost grows with the world model, like a real SG model
            sum(range(200))
        constraints = [f"constraint:pick({hits[0]})"] if hits else []
        # the object phrase grounds to the first hit, the root to the constraint (as the SG model's nodes)
        nodes = {p.address: [f"object:{h}" for h in hits[:1]] if p.type == "NP" else [] for p in phrases.walk()}
        nodes[phrases.address] = list(constraints)
        total = time.perf_counter() - start
        order = [p.address for p in phrases.bottom_up()]
        timings = {"total_s": total, "per_phrase_s": [total / len(order)] * len(order), "phrases": order}
        return FakeGrounding(constraints, nodes, timings, len(world_model.objects))


class FakeSGFactory:
    def __call__(self, seed: int) -> FakeSG:
        return FakeSG(random_state=seed)


class FakeToolkit:
    """Three scenes of 3, 4 and 5 objects (12 instructions) unless told otherwise."""

    def __init__(self, sizes: tuple[int, ...] = (3, 4, 5)) -> None:
        self.worlds = {f"scene{i + 1:02d}": make_scene(f"scene{i + 1:02d}", n, i) for i, n in enumerate(sizes)}
        self._instructions = make_instructions(self.worlds)
        self.perceive_calls = 0

    def instructions(self) -> list[FakeInstruction]:
        return self._instructions

    def scenes(self) -> list[str]:
        return sorted(self.worlds)

    def _objects(self, scene: Any) -> tuple[str, list[FakeObject]]:
        if isinstance(scene, FakeSpec):
            return scene.id, scene.objects
        return scene, self.worlds[scene]

    def observation(self, scene: Any) -> FakeObservation:
        sid, objects = self._objects(scene)
        return FakeObservation(sid, objects)

    def ground_truth(self, scene: Any) -> FakeTruth:
        return FakeTruth(self._objects(scene)[1])

    def generate_spec(self, n_objects: int, seed: int) -> FakeSpec:
        return FakeSpec(f"gen{n_objects}-{seed}", make_scene("gen", n_objects, seed % 3))

    def perceive(self, observation: FakeObservation, configuration: Any) -> WorldModel:
        """Candidate ids run in reverse order of the true ids (so the id mapping matters)."""
        self.perceive_calls += 1
        start = time.perf_counter()
        n = len(observation.objects)
        objects = []
        for k, o in enumerate(observation.objects):
            cid = f"c{n - k}"
            props = {"color": o.color, "geometry": GEOMETRY[o.kind]}
            if configuration == "complete":
                objects.append(PerceivedObject(cid, props))
            else:
                colors = {s.split("|")[0].split(":")[1] for s in configuration if s.startswith("cd:")}
                if o.color in colors:
                    objects.append(PerceivedObject(cid, {"color": o.color}))
        for _ in range(n if configuration == "complete" else max(len(objects), 1)):
            sum(range(500))
        return WorldModel(observation.scene_id, objects, [] if configuration == "complete" else list(configuration),
                          {"total_s": time.perf_counter() - start}, candidates=n)

    def match(self, world_model: WorldModel, ground_truth: FakeTruth) -> dict[str, str]:
        n = len(ground_truth.objects)
        return {o.id: ground_truth.objects[n - int(o.id[1:])].id for o in world_model.objects}

    def lpm_factory(self) -> FakeLPMFactory:
        return FakeLPMFactory()

    def sg_factory(self) -> FakeSGFactory:
        return FakeSGFactory()

    def check(self) -> None:
        from lpmtool.experiments.toolkit import check_toolkit

        check_toolkit(self, min_instructions=4)


class FakeGroundedToolkit(FakeToolkit):
    """Also makes generated worlds with instructions grounded in them (like the corpus generator)."""

    def world_with_instructions(self, n_objects: int, k: int, seed: int) -> tuple[FakeSpec, list[FakeInstruction]]:
        spec = self.generate_spec(n_objects, seed)
        # one instruction per colour+kind that is unique in the world, so the gold is unambiguous
        objects = [o for o in spec.objects
                   if sum(p.color == o.color and p.kind == o.kind for p in spec.objects) == 1]
        return spec, make_instructions({spec.id: objects[:k]})
