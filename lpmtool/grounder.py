"""The one library entry point of the chain: parse -> LPM -> perception -> SG -> reference semantics.

    from lpmtool.grounder import Grounder
    from lpmtool.evaluation.matching import TrueIds
    g = Grounder()                                   # loads the models once (never trains them)
    r = g.ground("scene01", "pick up the green cup")  # adaptive perception; complete=True for the baseline
    r.status, r.constraints, r.clarification, r.candidates, r.world_model, r.timings
    r = g.ground("frames/f1", "pick up the cup", noise="kinect", true_ids=TrueIds())  # a folder; true ids

`ground` takes a scene id, a scene spec path or an observation folder (rgb.png, depth.png, camera.json: a real
sensor's frame or ``lpmtool scenes render --save``), optionally with a depth-noise model, all read through the
one loader `Observations` (each source read once per grounder); or an `Observation` (or `Source`) already in
memory. `ground_world` is the chain's last step on its own: the SG and the reference semantics on a world model
the caller already has (experiments that ground on a truth world model or on stored world models).

The result says, besides the constraints, whether the instruction's object phrases resolved (`lpmtool.reference`):
``grounded``, ``ambiguous`` (with the candidates and a clarifying question whose alternatives are checked by
grounding each of them in the same world model; in adaptive mode the candidates' colours are perceived for the
question when the configuration computed none, `Pipeline.with_colors`) or ``nothing`` (with a message naming
the phrase). `scene` is the simulated scene the observation shows (None for a real frame). `true_ids` maps each
world-model object to the ground-truth object that the perception evaluator matches it to, when the caller
passes a mapper (`lpmtool.evaluation.matching.TrueIds`, which reads each scene's ground truth once): for display
and scoring only, computed after the chain has finished, never seen by a model.

The CLI's `ground`, `shell` and `execute`, and anything interactive, call this; timings follow ARCHITECTURE.md
(T1 LPM, T2/T4 perception, T3/T5 SG; the reference check is part of the SG time it follows).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lpmtool.language import INTERACTIVE_GRAMMAR, Phrase, parse_phrases
from lpmtool.reference import Resolution, object_phrases, resolve

#: a true-id mapper: (world model, the scene's ground-truth key or None) -> world-model id -> true id or None
TrueIdMapper = Callable[[Any, "str | None"], dict[str, "str | None"]]


@dataclass(frozen=True)
class Source:
    """An observation with what the chain's front ends need to know about where it came from."""

    observation: Any  # lpmtool.observation.Observation
    scene: str | None = None  # the simulated scene it shows (its id), None for a real frame
    truth: str | None = None  # what `lpmtool.world.get_ground_truth` reads for it (id or spec path), or None
    note: str | None = None  # one line for the user (estimated robot frame, depth noise), or None


class Observations:
    """The one observation loader: scene ids, scene spec paths and observation folders, with or without a
    depth-noise model (`lpmtool.observation_io.load_observation`); each (source, noise, seed) is read once."""

    def __init__(self) -> None:
        self._sources: dict[tuple[str, str, int], Source] = {}

    def load(self, source: str | Path, noise: str = "none", seed: int = 0) -> Source:
        """The observation of `source`; `BadInput` (unknown scene, bad folder, unknown noise model) before any
        work."""
        from lpmtool.observation_io import load_observation

        path = Path(source)
        folder = path.is_dir()
        key = (str(path.resolve()) if folder else str(source), noise, int(seed))
        if key not in self._sources:
            observation, scene, note = load_observation(str(source), noise, seed)
            truth = scene if folder or scene is None else str(source)
            self._sources[key] = Source(observation=observation, scene=scene, truth=truth, note=note)
        return self._sources[key]


@dataclass
class GroundResult:
    """Everything one instruction produced; `to_json()` is the `ground --json` object."""

    scene: str | None
    text: str
    mode: str  # adaptive | complete
    phrases: Phrase
    perceptual_symbols: list[str]
    world_model: Any  # lpmtool.world_model.WorldModel
    status: str
    constraints: list[str]
    message: str | None
    clarification: str | None
    candidates: list[str]
    alternatives: dict[str, str]
    nodes: dict[str, list[str]]
    symbol_space_size: int
    timings: dict[str, Any]
    true_ids: dict[str, str | None] = field(default_factory=dict)
    referents: dict[str, list[str]] = field(default_factory=dict)  # object phrase address -> object ids

    @property
    def root_constraints(self) -> list[str]:
        """The SG model's root planning constraints, before the reference semantics kept or refused them
        (experiment 3 scores these, as the paper scores the SG)."""
        return [s for s in self.nodes.get(self.phrases.address, []) if s.startswith("constraint:")]

    def true_id(self, object_id: str) -> str | None:
        """The ground-truth id of a world-model object (None when unmatched or when no mapper was passed)."""
        return self.true_ids.get(object_id)

    def referents_of_target(self) -> list[str]:
        """The objects the first command's target phrase grounded to."""
        ops = object_phrases(self.phrases)
        return list(self.referents.get(ops[0].address, [])) if ops else []

    def to_json(self) -> dict[str, Any]:
        objects = []
        for o in self.world_model.objects:
            d = o.to_dict()
            d["true_id"] = self.true_ids.get(o.id)
            objects.append(d)
        return {"scene": self.scene, "text": self.text, "mode": self.mode,
                "perceptual_symbols": self.perceptual_symbols, "objects": objects,
                "status": self.status, "constraints": self.constraints, "message": self.message,
                "clarification": self.clarification, "candidates": self.candidates,
                "alternatives": self.alternatives, "nodes": self.nodes,
                "symbol_space_size": self.symbol_space_size, "timings": self.timings}


class Grounder:
    """Models loaded once; `ground` runs the whole chain on one instruction.

    Parameters
    ----------
    models : folder with ``lpm.npz`` and ``sg.npz`` (default `lpmtool.paths.models_dir()`).
    beam_width : beam of both models (default: as trained).
    log : where notes go (default: one line on stderr).
    grammar : the grammar text is parsed with, ``extended`` (the default: what a person types, rewritten into
        the paper's words, `lpmtool.language.canonical`) or ``paper`` (the appendix).
    demand_pose : in adaptive runs, ``pd:6dof`` runs after grounding, on the objects the constraints name
        (referents and landmarks); every other object keeps ``pd:3dof`` (the SG reads no orientation: the
        constraints are those of posing everything, tests/test_demand_pose.py). False: pose every object the
        configuration asks ``pd:6dof`` for, before grounding.
    observations : the observation loader (default: a new one); a front end that reads its sources before the
        models load (the shell) passes its own, so that nothing is read twice.

    A missing, empty or incomplete models folder is a one-line `BadInput` naming `lpmtool train`: nothing is
    trained here (`lpmtool.shipped.models_folder`; the default ``models/`` gets the shipped models on first use).
    """

    #: the default of `demand_pose`
    demand_pose: bool = True

    def __init__(self, models: Path | None = None, *, beam_width: int | None = None,
                 log: Callable[[str], None] | None = None, grammar: str = INTERACTIVE_GRAMMAR,
                 observations: Observations | None = None) -> None:
        from lpmtool import shipped
        from lpmtool.models.lpm import LanguagePerceptionModel
        from lpmtool.models.sg import SymbolGroundingModel
        from lpmtool.perception import Pipeline
        from lpmtool.shipped import LPM_FILE, SG_FILE

        self.log = log or (lambda msg: print(f"lpmtool: {msg}", file=sys.stderr))
        self.beam_width = beam_width
        self.grammar = grammar
        self.observations = observations if observations is not None else Observations()
        if isinstance(models, tuple):  # (lpm, sg) already in memory: `Grounder.of`
            self.lpm, self.sg = models
            self.load_s = 0.0
            self.pipeline = Pipeline()
            return
        folder = shipped.models_folder(models, (LPM_FILE, SG_FILE), log=self.log)
        t0 = time.perf_counter()
        self.lpm = LanguagePerceptionModel.load(folder / LPM_FILE)
        self.sg = SymbolGroundingModel.load(folder / SG_FILE)
        self.load_s = time.perf_counter() - t0
        # the library's entry point serves sessions (shell, TUI, execute): an observation's segmentation and
        # computed elements are reused by the next instruction on it (`Pipeline.remember`); experiments and
        # benchmarks build theirs with `Grounder.of`, which never remembers
        self.pipeline = Pipeline(remember=True)

    @classmethod
    def of(cls, lpm: Any, sg: Any, *, beam_width: int | None = None, grammar: str = INTERACTIVE_GRAMMAR) -> Grounder:
        """A grounder on models already in memory (experiments, benchmarks)."""
        return cls((lpm, sg), beam_width=beam_width, grammar=grammar)  # type: ignore[arg-type]

    def observation(self, scene: str | Path, noise: str = "none", seed: int = 0) -> Any:
        """The observation of a scene id, spec path or observation folder (read once per grounder; renders come
        from the render cache)."""
        return self.observations.load(scene, noise, seed).observation

    def source(self, scene: str | Path | Source | Any, noise: str = "none", seed: int = 0) -> Source:
        """What `ground` reads `scene` as: a scene id, spec path or observation folder (read once per grounder),
        a `Source`, or an `Observation` in memory (no scene, no ground truth)."""
        if isinstance(scene, str | Path):
            return self.observations.load(scene, noise, seed)
        if isinstance(scene, Source):
            return scene
        return Source(observation=scene)

    def ground(self, scene: str | Path | Source | Any, text: str | Phrase, *, complete: bool = False,
               noise: str = "none", seed: int = 0, true_ids: TrueIdMapper | None = None) -> GroundResult:
        """Ground `text` in the observation of `scene`: a scene id, spec path or observation folder (with the
        depth-noise model `noise`, seeded by `seed`), a `Source`, or an `Observation` (no scene then).

        `true_ids` (e.g. `lpmtool.evaluation.matching.TrueIds()`): fills `GroundResult.true_ids` for display
        or scoring, after the chain has finished.
        """
        phrases = text if isinstance(text, Phrase) else parse_phrases(text, self.grammar)
        t0 = time.perf_counter()
        source = self.source(scene, noise, seed)
        observation = source.observation
        observation_s = time.perf_counter() - t0

        t_start = time.perf_counter()
        inference = self.lpm.infer(phrases, beam_width=self.beam_width)
        symbols = inference.root
        world_model = self._perceive(observation, symbols, complete, source.scene)
        result = self.ground_world(phrases, world_model, observation=observation, complete=complete,
                                   true_ids=true_ids, truth=source.truth)
        end_to_end_s = time.perf_counter() - t_start

        result.scene = source.scene
        result.perceptual_symbols = list(symbols)
        perception = result.timings.pop("perception")
        result.timings = {"t1_s": inference.total_s, **result.timings, "end_to_end_s": end_to_end_s,
                          "load_s": self.load_s, "observation_s": observation_s, "perception": perception}
        if not symbols and not complete:
            result.message = "the LPM inferred no perceptual symbol, so the world model is empty" + (
                f"; {result.message}" if result.message else "")
        return result

    def _perceive(self, observation: Any, symbols: list[str], complete: bool, scene: str | None) -> Any:
        """The world model of the configuration (complete: every element; no symbol: an empty world)."""
        from lpmtool.world_model import WorldModel

        if complete:
            return self.pipeline.perceive(observation, "complete")
        if symbols:  # pd:6dof waits for the grounding: only the objects the constraints name are registered
            return self.pipeline.perceive(observation, symbols, defer_6dof=self.demand_pose)
        return WorldModel(scene_id=scene or "", objects=[], configuration=[], timings={"total_s": 0.0})

    def ground_world(self, text: str | Phrase, world_model: Any, *, observation: Any = None,
                     complete: bool = False, true_ids: TrueIdMapper | None = None,
                     truth: str | None = None, pose: bool = True) -> GroundResult:
        """The chain's last step: ground `text` with the SG model in `world_model` and check its references.

        With the `observation` the world model was perceived from, an ambiguous answer's candidates get their
        colours perceived for the question where the configuration computed none (`Pipeline.with_colors`);
        without it the question uses what the world model holds. `complete` names the timings T5 (else T3).
        `true_ids(world_model, truth)` fills the true ids when given (`truth`: the scene's ground-truth key).
        ``pose=False`` leaves a deferred ``pd:6dof`` undone (experiment 3 times it apart, on a freshly perceived
        Υ*). The result has no perceptual symbols and no scene: `ground` fills them.
        """
        phrases = text if isinstance(text, Phrase) else parse_phrases(text, self.grammar)
        grounding = self.sg.ground(phrases, world_model, beam_width=self.beam_width)
        t_ref = time.perf_counter()
        resolution = resolve(phrases, grounding.nodes, grounding.constraints, world_model)  # (no question yet)
        if resolution.status == "ambiguous":
            # the question names the candidates by what perception knows of them: where the configuration
            # computed no colour (adaptive runs), perceive it for the candidates alone, then phrase the
            # question and check its alternatives (the groundings are those of the configuration's world model)
            if observation is not None:
                world_model = self.pipeline.with_colors(observation, world_model, resolution.candidates)
            resolution = self.resolve(phrases, grounding.nodes, grounding.constraints, world_model)
        reference_s = time.perf_counter() - t_ref
        if pose and resolution.constraints and world_model.deferred is not None:  # referents, landmarks: 6-DOF
            world_model = self.pipeline.pose_objects(world_model, constraint_objects(resolution.constraints))

        per = grounding.timings["per_phrase_s"]
        sg_key, perc_key = ("t5", "t4") if complete else ("t3", "t2")
        timings = {f"{perc_key}_s": world_model.timings.get("total_s", 0.0),
                   f"{sg_key}_s": grounding.timings["total_s"],
                   f"{sg_key}_per_phrase_s": grounding.timings["total_s"] / len(per) if per else 0.0,
                   f"{sg_key}_phrases_s": dict(zip(grounding.timings["phrases"], per, strict=True)),
                   "reference_s": reference_s, "perception": dict(world_model.timings)}
        result = GroundResult(
            scene=None, text=phrases.text, mode="complete" if complete else "adaptive", phrases=phrases,
            perceptual_symbols=[], world_model=world_model, status=resolution.status,
            constraints=resolution.constraints, message=resolution.message, clarification=resolution.clarification,
            candidates=resolution.candidates, alternatives=resolution.alternatives, nodes=grounding.nodes,
            symbol_space_size=grounding.space_size, timings=timings, referents=resolution.referents)
        if true_ids is not None:  # after the chain: for display and scoring only
            result.true_ids = true_ids(result.world_model, truth)
        return result

    def resolve(self, phrases: Phrase, nodes: dict[str, list[str]], constraints: list[str], world_model: Any
                ) -> Resolution:
        """Reference semantics over SG groundings, with clarifications checked by this SG model."""
        return resolve(phrases, nodes, constraints, world_model,
                       describe=lambda np_text: self.describe(np_text, world_model))

    def describe(self, np_text: str, world_model: Any) -> list[str]:
        """The objects the SG model grounds the object phrase `np_text` to in `world_model` (as the target
        of ``pick up``)."""
        phrases = parse_phrases(f"pick up {np_text}")
        ops = object_phrases(phrases)
        if len(ops) < 1:
            return []
        nodes = self.sg.ground(phrases, world_model, beam_width=self.beam_width).nodes
        target = min(ops, key=lambda o: o.depth)
        return [s.split(":", 1)[1] for s in nodes.get(target.address, []) if s.startswith("object:")]


def constraint_objects(constraints: list[str]) -> list[str]:
    """The world-model ids the planning constraints name (referents and landmarks), in order, once each."""
    from lpmtool.symbols import parse_task_symbol

    out: dict[str, None] = {}
    for c in constraints:
        out.update(dict.fromkeys(parse_task_symbol(c).objects))
    return list(out)
