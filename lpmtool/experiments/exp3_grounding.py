"""Experiment 3: symbol grounding on the adaptive world model Υ* (T3) against the complete one Υ (T5).

The SG model is trained leave-one-scene-out: to ground an instruction of scene s, the model was fitted on the
instructions of the other scenes only, so it has seen neither the instruction nor its world. (Leave-one-out per
instruction would let it learn the test scene's own objects from its nine sibling instructions; leaving the whole
scene out is the stricter, honest choice and costs 10 fits instead of 100.)

Training examples are the gold Γ^S annotations of the training instructions, with the scene's TRUE object ids
rewritten into world-model ids through the evaluator's `match_objects` (the SG model reasons over perceived
objects). Each training instruction gives one example on its scene's complete Υ and one on the adaptive Υ* made
with its gold perceptual configuration, so the model learns both kinds of world model it will be asked about.
An instruction whose referents perception did not find cannot be expressed in world-model ids and is skipped.

Accuracy: the root planning constraints, mapped back to true ids, must equal the gold root constraints as a set.
Time: the SG model's own ``per_phrase_s`` (Table 2 reports per-phrase ms), median of `repeats` runs.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from lpmtool.experiments.parallel import Executor
from lpmtool.experiments.progress import Reporter
from lpmtool.experiments.timing import median
from lpmtool.experiments.toolkit import Toolkit
from lpmtool.symbols.task import parse_task_symbol

UNMATCHED = "?"  # a world-model object that matches no true object


@dataclass
class GroundingRecord:
    instruction: str
    scene: str
    complexity: int
    phrases: int
    t3_phrase_s: float
    t5_phrase_s: float
    t3_total_s: float
    t5_total_s: float
    gold: list[str]
    adaptive_constraints: list[str]
    complete_constraints: list[str]
    adaptive_objects: int
    complete_objects: int
    # demand-driven pose: median seconds of registering the objects the Υ* constraints name, and their ids
    t2_pose_s: float = 0.0
    posed: list[str] | None = None
    # the batches those registrations logged (unit, candidates, seconds): `lpmtool.experiments.bounds` fits on them
    pose_calls: list[tuple[str, int, float]] = field(default_factory=list)

    @property
    def adaptive_correct(self) -> bool:
        return set(self.adaptive_constraints) == set(self.gold)

    @property
    def complete_correct(self) -> bool:
        return set(self.complete_constraints) == set(self.gold)

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "adaptive_correct": self.adaptive_correct,
                "complete_correct": self.complete_correct}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> GroundingRecord:
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})


def rename_objects(symbol: str, mapping: Mapping[str, str], missing: str | None = None) -> str | None:
    """`symbol` with its object ids renamed by `mapping`; an id not in it becomes `missing` (None: give up)."""
    renamed = parse_task_symbol(symbol).renamed(lambda oid: mapping.get(oid, missing))
    return None if renamed is None else renamed.name


def gold_constraints(instruction: Any) -> list[str]:
    """The gold planning constraints at the root (true object ids)."""
    return sorted(s for s in instruction.task.get("/", []) if s.startswith("constraint:"))


def to_world_model_ids(task_nodes: Mapping[str, Sequence[str]], true_to_wm: Mapping[str, str], *,
                       drop_unfound: bool = False) -> dict[str, list[str]] | None:
    """Gold Γ^S node map with true ids rewritten to world-model ids.

    A symbol about an object perception did not find makes the whole map None, or, with `drop_unfound`, is
    dropped (the models area's policy in `lpmtool.training.to_world_ids`: the example then teaches the
    model to express nothing for a referent that is not in the world model).
    """
    out: dict[str, list[str]] = {}
    for address, symbols in task_nodes.items():
        renamed = [rename_objects(s, true_to_wm) for s in symbols]
        if any(r is None for r in renamed) and not drop_unfound:
            return None
        out[address] = [r for r in renamed if r is not None]
    return out


def invert(match: Mapping[str, str]) -> dict[str, str]:
    """true id -> world-model id (the first candidate in id order when several overlap one object)."""
    out: dict[str, str] = {}
    for wm_id in sorted(match, key=_natural):
        out.setdefault(match[wm_id], wm_id)
    return out


def _natural(oid: str) -> tuple[str, int]:
    head = oid.rstrip("0123456789")
    tail = oid[len(head):]
    return head, int(tail) if tail else -1


def training_examples(instructions: Sequence[Any], toolkit: Toolkit, complete: Mapping[str, Any],
                      ground_truths: Mapping[str, Any], *, with_adaptive: bool = True, drop_unfound: bool = False,
                      reporter: Reporter | None = None) -> tuple[dict[str, list[tuple]], int]:
    """SG training examples per instruction id, and how many (instruction, world model) pairs were skipped.

    `complete` maps scene -> Υ (made by experiment 2); the gold-configuration Υ* are perceived here when
    `with_adaptive`. `drop_unfound`: see `to_world_model_ids`.
    """
    reporter = reporter or Reporter()
    observations: dict[str, Any] = {}
    matches = {s: invert(toolkit.match(wm, ground_truths[s])) for s, wm in complete.items()}
    examples: dict[str, list[tuple]] = {}
    skipped = 0
    with reporter.task("exp 3: SG training examples", len(instructions)) as advance:
        for inst in instructions:
            pairs = [(complete[inst.scene], matches[inst.scene])]
            if with_adaptive and inst.root_perceptual:
                obs = observations.setdefault(inst.scene, toolkit.observation(inst.scene))
                wm = toolkit.perceive(obs, list(inst.root_perceptual))
                pairs.append((wm, invert(toolkit.match(wm, ground_truths[inst.scene]))))
            examples[inst.id] = []
            for wm, true_to_wm in pairs:
                nodes = to_world_model_ids(inst.task, true_to_wm, drop_unfound=drop_unfound)
                if nodes is None:
                    skipped += 1
                else:
                    examples[inst.id].append((inst.phrases, wm, nodes))
            advance(1)
    return examples, skipped


def _fit_scene_model(factory: Any, seed: int, examples: list[tuple]) -> Any:
    model = factory(seed)
    model.fit(examples)
    return model


def scene_folds(scenes: Sequence[str], folds: int | None) -> list[list[str]]:
    """Leave-one-scene-out (``folds`` None or >= number of scenes), else `folds` groups of scenes in order."""
    scenes = sorted(scenes)
    if folds is None or folds >= len(scenes):
        return [[s] for s in scenes]
    if folds < 2:
        raise ValueError("the SG needs at least 2 scene folds")
    return [list(part) for part in np.array_split(np.array(scenes, dtype=object), folds)]


def train_scene_models(instructions: Sequence[Any], examples: Mapping[str, list[tuple]], factory: Any, *,
                       seed: int = 0, folds: int | None = None, executor: Executor | None = None,
                       reporter: Reporter | None = None) -> dict[str, Any]:
    """scene -> SG model fitted on the examples of the other scenes only.

    ``folds=None`` is leave-one-scene-out (one model per scene); K groups the scenes into K folds (``--quick``),
    each model still never having seen the scenes it grounds in.
    """
    executor = executor or Executor(1)
    reporter = reporter or Reporter()
    parts = scene_folds({i.scene for i in instructions}, folds)
    calls = []
    for held in parts:
        train = [e for i in instructions if i.scene not in held for e in examples.get(i.id, [])]
        if not train:
            raise ValueError(f"no SG training examples outside scenes {', '.join(held)}")
        calls.append((factory, seed, train))
    label = "leave-one-scene-out" if all(len(p) == 1 for p in parts) else f"{len(parts)} scene folds"
    with reporter.task(f"exp 3: SG fits ({label})", len(calls)) as advance:
        models = executor.map(_fit_scene_model, calls, advance)
    return {scene: model for held, model in zip(parts, models, strict=True) for scene in held}


def _ground_timed(grounder: Any, phrases: Any, world_model: Any, repeats: int, complete: bool
                  ) -> tuple[Any, float, float]:
    """The grounding (`Grounder.ground_world`) and the median of its SG times, per phrase and in all."""
    per_phrase, total = [], []
    result = None
    key = "t5_s" if complete else "t3_s"
    for _ in range(repeats):
        # a fresh WorldModel object per call, as a new observation gives: the SG keeps a world model's grounding
        # space for later inferences on the same object, and the timing must include building it; the deferred
        # pose is timed apart (`time_deferred_pose`, on a freshly perceived Υ*)
        result = grounder.ground_world(phrases, copy.copy(world_model), complete=complete, pose=False)
        total.append(result.timings[key])
        # per phrase: the whole inference over the phrases (the grounding space built from the world model
        # included; the phrases' own `per_phrase_s` leave it out)
        per_phrase.append(total[-1] / max(len(list(phrases.walk())), 1))
    return result, median(per_phrase), median(total)


def run_grounding(instructions: Sequence[Any], models: Mapping[str, Any], adaptive: Mapping[str, Any],
                  complete: Mapping[str, Any], ground_truths: Mapping[str, Any], toolkit: Toolkit, *,
                  repeats: int = 3, reporter: Reporter | None = None) -> list[GroundingRecord]:
    """T3/T5 per phrase and the grounded root constraints on Υ* and Υ, sequentially, after a warm-up; each
    instruction grounded through the chain's last step (`Grounder.ground_world`) with its scene's SG model."""
    from lpmtool.grounder import Grounder, constraint_objects

    reporter = reporter or Reporter()
    grounders = {scene: Grounder.of(None, model) for scene, model in models.items()}
    first = instructions[0]
    grounders[first.scene].ground_world(first.phrases, complete[first.scene], complete=True, pose=False)  # warm-up
    grounders[first.scene].ground_world(first.phrases, adaptive[first.id], pose=False)
    matches_complete = {s: toolkit.match(wm, ground_truths[s]) for s, wm in complete.items()}
    records = []
    with reporter.task("exp 3: SG timings", len(instructions)) as advance:
        for inst in instructions:
            grounder = grounders[inst.scene]
            y_star, y = adaptive[inst.id], complete[inst.scene]
            g_star, t3, t3_total = _ground_timed(grounder, inst.phrases, y_star, repeats, complete=False)
            g, t5, t5_total = _ground_timed(grounder, inst.phrases, y, repeats, complete=True)
            match_star = toolkit.match(y_star, ground_truths[inst.scene])
            pose_s, posed, pose_calls = 0.0, None, []
            if hasattr(toolkit, "pose_objects"):  # demand-driven pose: pd:6dof waits for these constraints' objects
                from lpmtool.experiments.exp2_perception import time_deferred_pose

                named = constraint_objects(g_star.root_constraints)
                pose_s, posed, pose_calls = time_deferred_pose(toolkit, toolkit.observation(inst.scene),
                                                               list(y_star.configuration), named, repeats)
            records.append(GroundingRecord(
                instruction=inst.id, scene=inst.scene, complexity=len(ground_truths[inst.scene].objects),
                phrases=len(list(inst.phrases.walk())), t3_phrase_s=t3, t5_phrase_s=t5, t3_total_s=t3_total,
                t5_total_s=t5_total, gold=gold_constraints(inst),
                adaptive_constraints=mapped_constraints(g_star.root_constraints, match_star),
                complete_constraints=mapped_constraints(g.root_constraints, matches_complete[inst.scene]),
                adaptive_objects=len(y_star.objects), complete_objects=len(y.objects), t2_pose_s=pose_s,
                posed=posed, pose_calls=pose_calls))
            advance(1)
    return records


def true_constraints(grounding: Any, match: Mapping[str, str]) -> list[str]:
    """A grounding's root planning constraints with world-model ids mapped to true ids ("?" if unmatched)."""
    return mapped_constraints(getattr(grounding, "constraints", []) or [], match)


def mapped_constraints(constraints: Sequence[str], match: Mapping[str, str]) -> list[str]:
    """Root planning constraints with world-model ids mapped to true ids ("?" if unmatched), sorted."""
    out = []
    for c in constraints:
        name = str(c)
        if name.startswith("constraint:"):
            out.append(rename_objects(name, match, missing=UNMATCHED) or name)
    return sorted(out)
