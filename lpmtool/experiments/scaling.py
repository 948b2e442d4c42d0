"""Beyond the paper: complete vs adaptive perception and SG on generated worlds of 5 to 100 objects.

The paper stops at 20 objects. For each size, a world is generated and a few instructions grounded in it are
made by the corpus generator (the toolkit's `world_with_instructions`; gold Γ^P and Γ^S come with them). The
LPM (fitted on the shipped corpus) infers the configuration from the words alone (T1), adaptive perception runs
it (T2), complete perception runs everything (T4), and the SG model (fitted on the shipped corpus) grounds the
instruction in both world models (T3, T5 per phrase); SG accuracy against the gold constraints is kept too.
A toolkit without `world_with_instructions` gets `generate_spec` worlds and a seeded sample of corpus
instructions instead: run-time only (their referents may be absent), accuracy NaN.
Timings are sequential, after a warm-up per world, median of `repeats`.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pandas as pd

from lpmtool.experiments.progress import Reporter
from lpmtool.experiments.stats import mean_ci
from lpmtool.experiments.timing import median, reported_seconds, timed
from lpmtool.experiments.toolkit import Toolkit


@dataclass
class ScalingRecord:
    objects: int
    instruction: str
    t1_s: float
    t2_s: float
    t4_s: float
    t3_phrase_s: float
    t5_phrase_s: float
    adaptive_objects: int
    complete_objects: int
    adaptive_correct: float = float("nan")  # 1.0 / 0.0, NaN when the instruction is not grounded in this world
    complete_correct: float = float("nan")
    t2_pose_s: float = 0.0  # the part of t2_s that registered the constraints' objects after grounding
    posed_objects: int = 0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ScalingRecord:
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})


def _per_phrase(model: Any, phrases: Any, wm: Any, repeats: int) -> tuple[Any, float]:
    n = max(len(list(phrases.walk())), 1)
    out = []
    g = None
    for _ in range(repeats):
        g, s = timed(model.ground, phrases, copy.copy(wm))  # a new object: the timing builds its grounding space
        out.append(reported_seconds(getattr(g, "timings", None), "total_s", s) / n)  # (as exp. 3: all of it)
    return g, median(out)


def _world(toolkit: Toolkit, n: int, per_world: int, seed: int, corpus: Sequence[Any], rng: np.random.Generator
           ) -> tuple[Any, list[Any], bool]:
    make = getattr(toolkit, "world_with_instructions", None)
    if make is not None:
        spec, instructions = make(n, per_world, seed)
        return spec, list(instructions)[:per_world], True
    picks = rng.choice(len(corpus), size=min(per_world, len(corpus)), replace=False)
    return toolkit.generate_spec(n, seed), [corpus[int(i)] for i in picks], False


def run_scaling(toolkit: Toolkit, instructions: Sequence[Any], lpm: Any, sg: Any, *,
                sizes: Sequence[int] = (5, 10, 20, 40, 70, 100), per_world: int = 5, repeats: int = 3,
                seed: int = 0, reporter: Reporter | None = None) -> list[ScalingRecord]:
    """Per (world size, instruction): T1, T2, T4, T3, T5 medians, the sizes of Υ* and Υ, and SG accuracy."""
    from lpmtool.experiments.exp2_perception import perceive_adaptive, time_deferred_pose
    from lpmtool.experiments.exp3_grounding import gold_constraints, true_constraints
    from lpmtool.grounder import constraint_objects

    reporter = reporter or Reporter()
    rng = np.random.default_rng(np.random.SeedSequence([seed, 7]))
    records = []
    with reporter.task("scaling: generated worlds", len(sizes) * per_world) as advance:
        for n in sizes:
            spec, world_instructions, grounded = _world(toolkit, int(n), per_world, seed + int(n), instructions, rng)
            obs = toolkit.observation(spec)
            truth = toolkit.ground_truth(spec) if grounded else None
            toolkit.perceive(obs, "complete")  # warm-up for this world (and its render cache)
            for inst in world_instructions:
                t1, t2, t4 = [], [], []
                adaptive = complete = None
                for _ in range(repeats):
                    predicted, s = timed(lpm.predict, inst.phrases)
                    t1.append(s)
                    config = list(predicted)
                    adaptive, s = timed(perceive_adaptive, toolkit, obs, config)
                    t2.append(reported_seconds(adaptive.timings, "total_s", s))
                    complete, s = timed(toolkit.perceive, obs, "complete")
                    t4.append(reported_seconds(complete.timings, "total_s", s))
                adaptive.deferred = None  # (the deferred pose is timed on fresh runs below)
                g_star, t3 = _per_phrase(sg, inst.phrases, adaptive, repeats)
                g, t5 = _per_phrase(sg, inst.phrases, complete, repeats)
                # demand-driven pose: registering what the constraints name is part of adaptive perception
                pose_s, posed, _ = time_deferred_pose(
                    toolkit, obs, list(adaptive.configuration),
                    constraint_objects([str(c) for c in getattr(g_star, "constraints", []) or []]), repeats)
                record = ScalingRecord(
                    objects=int(n), instruction=inst.id, t1_s=median(t1), t2_s=median(t2) + pose_s,
                    t4_s=median(t4), t3_phrase_s=t3, t5_phrase_s=t5, adaptive_objects=len(adaptive.objects),
                    complete_objects=len(complete.objects), t2_pose_s=pose_s, posed_objects=len(posed))
                if truth is not None:
                    gold = set(gold_constraints(inst))
                    record.adaptive_correct = float(set(true_constraints(g_star, toolkit.match(adaptive, truth)))
                                                    == gold)
                    record.complete_correct = float(set(true_constraints(g, toolkit.match(complete, truth)))
                                                    == gold)
                records.append(record)
                advance(1)
    return records


def scaling_table(records: Sequence[ScalingRecord]) -> pd.DataFrame:
    """One row per world size: mean ± 95% CI of T4, T1+T2 (s) and T5, T3 (ms per phrase), and Υ*/Υ sizes."""
    rows = []
    for n in sorted({r.objects for r in records}):
        group = [r for r in records if r.objects == n]
        row: dict[str, Any] = {"objects": n, "instructions": len(group)}
        for name, values in (("T4_s", [r.t4_s for r in group]), ("T1T2_s", [r.t1_s + r.t2_s for r in group]),
                             ("T2_s", [r.t2_s for r in group]),
                             ("T5_ms", [1000 * r.t5_phrase_s for r in group]),
                             ("T3_ms", [1000 * r.t3_phrase_s for r in group])):
            s = mean_ci(values)
            row[name], row[f"{name}_ci"] = s.mean, s.half_width
        row["complete_objects"] = float(np.mean([r.complete_objects for r in group]))
        row["adaptive_objects"] = float(np.mean([r.adaptive_objects for r in group]))
        row["sg_accuracy_adaptive"] = _nanmean([r.adaptive_correct for r in group])
        row["sg_accuracy_complete"] = _nanmean([r.complete_correct for r in group])
        rows.append(row)
    return pd.DataFrame(rows)


def growth(df: pd.DataFrame, column: str) -> float:
    """Largest world's value over the smallest world's (how much a run-time grows across the sweep)."""
    if len(df) < 2 or df[column].iloc[0] == 0:
        return float("nan")
    return float(df[column].iloc[-1] / df[column].iloc[0])


def _nanmean(values: Sequence[float]) -> float:
    x = np.asarray(values, dtype=float)
    return float(np.nanmean(x)) if np.isfinite(x).any() else float("nan")
