"""Beyond the paper: complete vs adaptive perception and SG on generated worlds of 5 to 100 objects.

The paper stops at 20 objects. Here `generate_spec(n, seed)` builds worlds of each size; a few corpus
instructions (a seeded sample) are run on each: the LPM (fitted on the whole corpus) infers the configuration
from the words alone (T1), adaptive perception runs it (T2), complete perception runs everything (T4), and the SG
model grounds the instruction in both world models (T3, T5 per phrase). The instructions were written for the
shipped scenes, so their referents may be absent from a generated world: this study measures run-time, not
accuracy. Timings are sequential, after a warm-up, median of `repeats`.
"""

from __future__ import annotations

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

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ScalingRecord:
        return cls(**{k: d[k] for k in cls.__dataclass_fields__})


def _per_phrase(model: Any, phrases: Any, wm: Any, repeats: int) -> float:
    n = max(len(list(phrases.walk())), 1)
    out = []
    for _ in range(repeats):
        g, s = timed(model.ground, phrases, wm)
        out.append(reported_seconds(getattr(g, "timings", None), "per_phrase_s", s / n))
    return median(out)


def run_scaling(toolkit: Toolkit, instructions: Sequence[Any], lpm: Any, sg: Any, *,
                sizes: Sequence[int] = (5, 10, 20, 40, 70, 100), per_world: int = 5, repeats: int = 3,
                seed: int = 0, reporter: Reporter | None = None) -> list[ScalingRecord]:
    """Per (world size, instruction): T1, T2, T4, T3, T5 medians and the sizes of Υ* and Υ."""
    reporter = reporter or Reporter()
    rng = np.random.default_rng(np.random.SeedSequence([seed, 7]))
    records = []
    with reporter.task("scaling: generated worlds", len(sizes) * per_world) as advance:
        for n in sizes:
            spec = toolkit.generate_spec(int(n), seed + int(n))
            obs = toolkit.observation(spec)
            toolkit.perceive(obs, "complete")  # warm-up for this world (and its render cache)
            picks = rng.choice(len(instructions), size=min(per_world, len(instructions)), replace=False)
            for idx in picks:
                inst = instructions[int(idx)]
                t1, t2, t4 = [], [], []
                adaptive = complete = None
                config: list[str] = []
                for _ in range(repeats):
                    predicted, s = timed(lpm.predict, inst.phrases)
                    config = list(predicted)
                    t1.append(s)
                    adaptive, s = timed(toolkit.perceive, obs, config)
                    t2.append(reported_seconds(adaptive.timings, "total_s", s))
                    complete, s = timed(toolkit.perceive, obs, "complete")
                    t4.append(reported_seconds(complete.timings, "total_s", s))
                records.append(ScalingRecord(
                    objects=int(n), instruction=inst.id, t1_s=median(t1), t2_s=median(t2), t4_s=median(t4),
                    t3_phrase_s=_per_phrase(sg, inst.phrases, adaptive, repeats),
                    t5_phrase_s=_per_phrase(sg, inst.phrases, complete, repeats),
                    adaptive_objects=len(adaptive.objects), complete_objects=len(complete.objects)))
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
        rows.append(row)
    return pd.DataFrame(rows)


def growth(df: pd.DataFrame, column: str) -> float:
    """Largest world's value over the smallest world's (how much a run-time grows across the sweep)."""
    if len(df) < 2 or df[column].iloc[0] == 0:
        return float("nan")
    return float(df[column].iloc[-1] / df[column].iloc[0])
