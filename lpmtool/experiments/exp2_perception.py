"""Experiment 2: LPM inference plus adaptive perception (T1 + T2) against complete perception (T4).

For every instruction: T1 is the inference time of the instruction's held-out LPM (leave-one-out, as the paper:
the model never saw the instruction), T2 the adaptive perception run with the configuration that LPM inferred,
T4 complete perception of the same observation. Both perception times are the pipeline's own ``total_s``
(point cloud, segmentation and elements; rendering is not perception). World complexity is the number of
objects in the scene, the paper's grouping of Table 1.

The world models of the last repeat are kept: experiment 3 grounds the instruction in them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple

from lpmtool.experiments.exp1_lpm_accuracy import LooResult
from lpmtool.experiments.progress import Reporter
from lpmtool.experiments.timing import median, reported_seconds, timed
from lpmtool.experiments.toolkit import Toolkit


@dataclass
class PerceptionRecord:
    instruction: str
    scene: str
    complexity: int
    configuration: list[str]
    t1_s: float
    t2_s: float
    t4_s: float
    adaptive_objects: int
    complete_objects: int
    # medians of each side's segmentation_s (the work both share; `lpmtool.experiments.bounds` leaves it out)
    t2_segmentation_s: float = float("nan")
    t4_segmentation_s: float = float("nan")
    # demand-driven pose: the part of t2_s that registered, after grounding, the objects the constraints name
    # (`posed`, world-model ids; None where the toolkit does not defer pd:6dof); added by `add_deferred_pose`
    t2_pose_s: float = 0.0
    posed: list[str] | None = None

    @property
    def t1t2_s(self) -> float:
        return self.t1_s + self.t2_s

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "t1t2_s": self.t1t2_s}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PerceptionRecord:
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})


@dataclass
class PerceptionRun:
    """Experiment 2's records plus what experiment 3 needs: the world models and the ground truths."""

    records: list[PerceptionRecord]
    adaptive: dict[str, Any] = field(default_factory=dict)  # instruction id -> Υ*
    complete: dict[str, Any] = field(default_factory=dict)  # scene id -> Υ
    ground_truths: dict[str, Any] = field(default_factory=dict)  # scene id -> GroundTruth


def perceive_adaptive(toolkit: Toolkit, observation: Any, configuration: Any) -> Any:
    """Adaptive perception as the chain runs it: pd:6dof deferred until the grounding names the objects to pose
    (demand-driven pose), where the toolkit can (`pose_objects`); else everything the configuration asks."""
    if hasattr(toolkit, "pose_objects") and configuration:
        return toolkit.perceive(observation, configuration, defer_6dof=True)
    return toolkit.perceive(observation, configuration)


class DeferredPose(NamedTuple):
    """What registering the objects the constraints name cost (`time_deferred_pose`)."""

    seconds: float  # median over the repeats
    posed: list[str]  # the world-model ids registered
    calls: list[tuple[str, int, float]]  # the batches every repeat logged (unit, candidates, seconds)


def time_deferred_pose(toolkit: Toolkit, observation: Any, configuration: Any, ids: Sequence[str],
                       repeats: int) -> DeferredPose:
    """Median seconds of registering the objects `ids` after grounding (the deferred pd:6dof), each repeat on
    a freshly perceived Υ* so that no preparation is reused, the ids registered ([] and 0 s: nothing) and the
    batches the registrations logged (the small batches `lpmtool.experiments.bounds` fits each unit on too)."""
    if not ids or not hasattr(toolkit, "pose_objects") or not configuration:
        return DeferredPose(0.0, [], [])
    times, posed, calls = [], [], []
    for _ in range(max(repeats, 1)):
        world_model = perceive_adaptive(toolkit, observation, configuration)  # untimed: T2 timed it already
        if getattr(world_model, "deferred", None) is None:
            return DeferredPose(0.0, [], [])
        out, s = timed(toolkit.pose_objects, world_model, list(ids))
        times.append(reported_seconds(out.timings, "deferred_pose_s", s) if out is not world_model else 0.0)
        posed = [o.id for o in out.objects if o.has("orientation")]
        calls += list(getattr(out, "unit_calls", ()) or ())[len(getattr(world_model, "unit_calls", ()) or ()):]
    return DeferredPose(median(times), posed, calls)


def add_deferred_pose(perception: Sequence[PerceptionRecord], grounding: Sequence[Any]) -> None:
    """Fold experiment 3's deferred-pose times into T2 (adaptive perception includes registering what the
    constraints name)."""
    by_id = {g.instruction: g for g in grounding}
    for r in perception:
        g = by_id.get(r.instruction)
        if g is None or r.posed is None or getattr(g, "posed", None) is None:
            continue
        r.t2_s += g.t2_pose_s
        r.t2_pose_s, r.posed = g.t2_pose_s, list(g.posed)


def scene_complexities(toolkit: Toolkit, scenes: Sequence[str]) -> dict[str, int]:
    """Objects per scene (the paper's world complexity), from the scene's ground truth."""
    return {s: len(toolkit.ground_truth(s).objects) for s in scenes}


def run_perception(instructions: Sequence[Any], held_out: Sequence[LooResult], toolkit: Toolkit, *,
                   repeats: int = 3, reporter: Reporter | None = None) -> PerceptionRun:
    """Measure T1, T2 and T4 for every instruction, sequentially, after a warm-up.

    Parameters
    ----------
    held_out : one result per instruction (same order), each with its fitted held-out `model` and `predicted`
        root symbols (the adaptive configuration).
    repeats : timed runs per instruction and measurement; the median is kept.
    """
    if repeats < 1:
        raise ValueError("repeats must be >= 1")
    reporter = reporter or Reporter()
    by_id = {r.instruction: r for r in held_out}
    scenes = sorted({i.scene for i in instructions})
    observations, truths = {}, {}
    with reporter.task("exp 2: observations", len(scenes)) as advance:  # a fresh clone renders them here
        for s in scenes:
            observations[s] = toolkit.observation(s)  # renders are not perception: outside timing
            truths[s] = toolkit.ground_truth(s)
            advance(1)
    run = PerceptionRun(records=[], ground_truths=truths)

    first = instructions[0]
    toolkit.perceive(observations[first.scene], "complete")  # warm-up: imports, caches, lazy models
    toolkit.perceive(observations[first.scene], list(by_id[first.id].predicted))
    if by_id[first.id].model is not None:
        by_id[first.id].model.predict(first.phrases)

    with reporter.task("exp 2: perception timings", len(instructions)) as advance:
        for inst in instructions:
            result = by_id[inst.id]
            if result.model is None:
                raise ValueError(f"no held-out model for {inst.id}: run leave-one-out with keep_models=True")
            config = list(result.predicted)
            obs = observations[inst.scene]
            t1, t2, t4, seg2, seg4 = [], [], [], [], []
            demand = hasattr(toolkit, "pose_objects")
            adaptive = complete = None
            for _ in range(repeats):  # interleaved, so a change in machine load hits both sides alike
                _, s = timed(result.model.predict, inst.phrases)
                t1.append(s)
                adaptive, s = timed(perceive_adaptive, toolkit, obs, config)
                t2.append(reported_seconds(adaptive.timings, "total_s", s))
                seg2.append(reported_seconds(adaptive.timings, "segmentation_s", float("nan")))
                complete, s = timed(toolkit.perceive, obs, "complete")
                t4.append(reported_seconds(complete.timings, "total_s", s))
                seg4.append(reported_seconds(complete.timings, "segmentation_s", float("nan")))
            adaptive.deferred = None  # experiment 3 times the deferred pose on fresh runs: free the candidates
            run.adaptive[inst.id] = adaptive
            run.complete.setdefault(inst.scene, complete)
            run.records.append(PerceptionRecord(
                instruction=inst.id, scene=inst.scene, complexity=len(truths[inst.scene].objects),
                configuration=config, t1_s=median(t1), t2_s=median(t2), t4_s=median(t4),
                adaptive_objects=len(adaptive.objects), complete_objects=len(complete.objects),
                t2_segmentation_s=median(seg2), t4_segmentation_s=median(seg4), posed=[] if demand else None))
            advance(1)
    return run
