"""The one library entry point of the chain: parse -> LPM -> perception -> SG -> reference semantics.

    from lpmtool.grounder import Grounder
    g = Grounder()                                   # loads the models once (never trains them)
    r = g.ground("scene01", "pick up the green cup")  # adaptive perception; complete=True for the baseline
    r.status, r.constraints, r.clarification, r.candidates, r.world_model, r.timings

`ground` works on a scene id (a rendered simulated scene) or on an `Observation` already in memory. The result
says, besides the constraints, whether the instruction's object phrases resolved (`lpmtool.reference`):
``grounded``, ``ambiguous`` (with the candidates and a clarifying question whose alternatives are checked by
grounding each of them in the same world model; in adaptive mode the candidates' colours are perceived for the
question when the configuration computed none, `Pipeline.with_colors`) or ``nothing`` (with a message naming
the phrase). For a
simulated scene, `true_ids` maps each world-model object to the ground-truth object that the perception
evaluator matches it to: for display and scoring only, computed after the chain has finished, never seen by
a model.

The CLI's `ground`, and anything interactive, call this; timings follow ARCHITECTURE.md (T1 LPM, T2/T4
perception, T3/T5 SG; the reference check is part of the SG time it follows).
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

    def true_id(self, object_id: str) -> str | None:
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

    A missing, empty or incomplete models folder is a one-line `BadInput` naming `lpmtool train`: nothing is
    trained here (`lpmtool.shipped.models_folder`; the default ``models/`` gets the shipped models on first use).
    """

    #: the default of `demand_pose`
    demand_pose: bool = True

    def __init__(self, models: Path | None = None, *, beam_width: int | None = None,
                 log: Callable[[str], None] | None = None, grammar: str = INTERACTIVE_GRAMMAR) -> None:
        from lpmtool import shipped
        from lpmtool.models.lpm import LanguagePerceptionModel
        from lpmtool.models.sg import SymbolGroundingModel
        from lpmtool.perception import Pipeline
        from lpmtool.training import LPM_FILE, SG_FILE

        self.log = log or (lambda msg: print(f"lpmtool: {msg}", file=sys.stderr))
        self.beam_width = beam_width
        self.grammar = grammar
        self._observations: dict[str, Any] = {}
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

    def observation(self, scene: str | Path) -> Any:
        """The observation of a scene id or spec path (rendered once per process, then from the render cache)."""
        from lpmtool.world import get_observation, load_spec

        key = str(scene)
        if key not in self._observations:
            spec = load_spec(scene)  # unknown scene -> BadInput before any work
            self._observations[key] = get_observation(spec)
        return self._observations[key]

    def ground(self, scene: str | Path | Any, text: str | Phrase, *, complete: bool = False) -> GroundResult:
        """Ground `text` in the observation of `scene` (a scene id or an `Observation`)."""
        from lpmtool.world_model import WorldModel

        phrases = text if isinstance(text, Phrase) else parse_phrases(text, self.grammar)
        scene_id = str(scene) if isinstance(scene, str | Path) else None
        t0 = time.perf_counter()
        observation = self.observation(scene) if isinstance(scene, str | Path) else scene
        observation_s = time.perf_counter() - t0

        t_start = time.perf_counter()
        inference = self.lpm.infer(phrases, beam_width=self.beam_width)
        symbols = inference.root
        if complete:
            world_model = self.pipeline.perceive(observation, "complete")
        elif symbols:  # pd:6dof waits for the grounding: only the objects the constraints name are registered
            world_model = self.pipeline.perceive(observation, symbols, defer_6dof=self.demand_pose)
        else:
            world_model = WorldModel(scene_id=scene_id or "", objects=[], configuration=[],
                                     timings={"total_s": 0.0})
        grounding = self.sg.ground(phrases, world_model, beam_width=self.beam_width)
        t_ref = time.perf_counter()
        resolution = resolve(phrases, grounding.nodes, grounding.constraints, world_model)  # (no question yet)
        if resolution.status == "ambiguous":
            # the question names the candidates by what perception knows of them: where the configuration
            # computed no colour (adaptive runs), perceive it for the candidates alone, then phrase the
            # question and check its alternatives (the groundings are those of the configuration's world model)
            world_model = self.pipeline.with_colors(observation, world_model, resolution.candidates)
            resolution = self.resolve(phrases, grounding.nodes, grounding.constraints, world_model)
        reference_s = time.perf_counter() - t_ref
        if resolution.constraints and world_model.deferred is not None:  # referents and landmarks: 6-DOF now
            world_model = self.pipeline.pose_objects(world_model, constraint_objects(resolution.constraints))
        end_to_end_s = time.perf_counter() - t_start

        per = grounding.timings["per_phrase_s"]
        sg_key, perc_key = ("t5", "t4") if complete else ("t3", "t2")
        timings = {"t1_s": inference.total_s, f"{perc_key}_s": world_model.timings.get("total_s", 0.0),
                   f"{sg_key}_s": grounding.timings["total_s"],
                   f"{sg_key}_per_phrase_s": grounding.timings["total_s"] / len(per) if per else 0.0,
                   f"{sg_key}_phrases_s": dict(zip(grounding.timings["phrases"], per, strict=True)),
                   "reference_s": reference_s, "end_to_end_s": end_to_end_s, "load_s": self.load_s,
                   "observation_s": observation_s, "perception": dict(world_model.timings)}
        message = resolution.message
        if not symbols and not complete:
            message = "the LPM inferred no perceptual symbol, so the world model is empty" + (
                f"; {message}" if message else "")
        result = GroundResult(
            scene=scene_id, text=phrases.text, mode="complete" if complete else "adaptive", phrases=phrases,
            perceptual_symbols=list(symbols), world_model=world_model, status=resolution.status,
            constraints=resolution.constraints, message=message, clarification=resolution.clarification,
            candidates=resolution.candidates, alternatives=resolution.alternatives, nodes=grounding.nodes,
            symbol_space_size=grounding.space_size, timings=timings, referents=resolution.referents)
        if scene_id is not None:
            result.true_ids = true_ids(world_model, scene_id)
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


def true_ids(world_model: Any, scene: str) -> dict[str, str | None]:
    """World-model id -> matched ground-truth id in a simulated scene (None where no object matches)."""
    from lpmtool.training import world_to_true

    try:
        mapping = world_to_true(world_model, scene)
    except Exception:  # a scene without ground truth (not simulated): no true ids
        return {o.id: None for o in world_model.objects}
    return {o.id: mapping.get(o.id) for o in world_model.objects}

