"""Experiment 1: LPM root-level accuracy as a function of the training fraction, plus leave-one-out.

For each training fraction k in 0.2, 0.3, ..., 0.9, `trials` validation experiments (15 in the paper) each draw a
fresh random training sample of round(k·N) instructions (seeded from the run's seed, k and the trial number, so a
run is reproducible and independent of the number of workers), fit an LPM on it and score it on the rest.
Leave-one-out fits N models, each on all but one instruction; its predictions drive adaptive perception in
experiment 2, and its fitted models are returned so that T1 can be timed later in the main process.

Accuracy is the paper's root-level accuracy: an instruction counts as correct when the set of root perceptual
symbols the LPM infers equals the gold set exactly.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from lpmtool.experiments.parallel import Executor
from lpmtool.experiments.progress import Reporter
from lpmtool.experiments.stats import mean_ci

PAPER_FRACTIONS = (0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)


@dataclass(frozen=True)
class Split:
    """One validation experiment: which instructions train and which test (indices into the corpus)."""

    fraction: float
    trial: int
    seed: int
    train: tuple[int, ...]
    test: tuple[int, ...]


@dataclass
class TrialResult:
    fraction: float
    trial: int
    n_train: int
    n_test: int
    correct: int

    @property
    def accuracy(self) -> float:
        return self.correct / self.n_test if self.n_test else float("nan")


@dataclass
class LooResult:
    """Leave-one-out outcome for one instruction; `model` is the LPM fitted without it (not serialised)."""

    instruction: str
    predicted: list[str]
    gold: list[str]
    model: Any = field(default=None, repr=False, compare=False)

    @property
    def correct(self) -> bool:
        return root_match(self.predicted, self.gold)


def root_match(predicted: Sequence[str], gold: Sequence[str]) -> bool:
    """The paper's root-level criterion: exact set equality of the root symbols."""
    return set(predicted) == set(gold)


def fraction_grid(start: float = 0.2, stop: float = 0.9, step: float = 0.1) -> list[float]:
    """``[0.2, 0.3, ..., 0.9]`` without floating-point drift (values rounded to 6 places)."""
    n = int(round((stop - start) / step)) + 1
    return [round(start + i * step, 6) for i in range(n)]


def make_splits(n: int, fractions: Sequence[float], trials: int, seed: int) -> list[Split]:
    """The random training samples, one per (fraction, trial), each with its own seed sequence."""
    if n < 2:
        raise ValueError("need at least 2 instructions to split into training and test")
    splits = []
    for fi, k in enumerate(fractions):
        n_train = min(max(int(round(k * n)), 1), n - 1)
        for t in range(trials):
            ss = np.random.SeedSequence([seed, fi, t])
            rng = np.random.default_rng(ss)
            order = rng.permutation(n)
            trial_seed = int(ss.generate_state(1)[0] % (2**31 - 1))
            splits.append(Split(float(k), t, trial_seed, tuple(sorted(order[:n_train].tolist())),
                                tuple(sorted(order[n_train:].tolist()))))
    return splits


def _fit_and_score(factory: Any, instructions: Sequence[Any], split: Split) -> TrialResult:
    model = factory(split.seed)
    model.fit([instructions[i] for i in split.train])
    correct = sum(root_match(model.predict(instructions[i].phrases), instructions[i].root_perceptual)
                  for i in split.test)
    return TrialResult(split.fraction, split.trial, len(split.train), len(split.test), int(correct))


def _fit_fold(factory: Any, instructions: Sequence[Any], held_out: Sequence[int], seed: int,
              keep_model: bool) -> list[LooResult]:
    skip = set(held_out)
    model = factory(seed)
    model.fit([x for j, x in enumerate(instructions) if j not in skip])
    return [LooResult(instructions[i].id, list(model.predict(instructions[i].phrases)),
                      list(instructions[i].root_perceptual), model if keep_model else None) for i in held_out]


def held_out_folds(n: int, folds: int | None, seed: int) -> list[list[int]]:
    """Leave-one-out (``folds`` None or >= n) or `folds` seeded random folds of near-equal size."""
    if folds is None or folds >= n:
        return [[i] for i in range(n)]
    if folds < 2:
        raise ValueError("cross-validation needs at least 2 folds")
    order = np.random.default_rng(np.random.SeedSequence([seed, 99])).permutation(n)
    return [sorted(int(i) for i in part) for part in np.array_split(order, folds)]


def run_fraction_sweep(instructions: Sequence[Any], factory: Any, *, fractions: Sequence[float] = PAPER_FRACTIONS,
                       trials: int = 15, seed: int = 0, executor: Executor | None = None,
                       reporter: Reporter | None = None) -> list[TrialResult]:
    """All (fraction, trial) validation experiments; results in (fraction, trial) order."""
    splits = make_splits(len(instructions), fractions, trials, seed)
    executor = executor or Executor(1)
    reporter = reporter or Reporter()
    with reporter.task("exp 1: training-fraction sweep", len(splits)) as advance:
        return executor.map(_fit_and_score, [(factory, instructions, s) for s in splits], advance)


def run_leave_one_out(instructions: Sequence[Any], factory: Any, *, seed: int = 0, folds: int | None = None,
                      keep_models: bool = True, executor: Executor | None = None,
                      reporter: Reporter | None = None) -> list[LooResult]:
    """Held-out predictions for every instruction, in corpus order.

    ``folds=None`` is the paper's leave-one-out (one LPM per instruction, fitted on all the others; plotted at
    k = 0.99). A number of folds gives K-fold cross-validation instead (``--quick`` uses it to save fits); each
    instruction is still predicted by a model that never saw it.
    """
    executor = executor or Executor(1)
    reporter = reporter or Reporter()
    parts = held_out_folds(len(instructions), folds, seed)
    label = "exp 1: leave-one-out" if len(parts) == len(instructions) else f"exp 1: {len(parts)}-fold CV"
    with reporter.task(label, len(parts)) as advance:
        per_fold = executor.map(_fit_fold, [(factory, instructions, p, seed, keep_models) for p in parts], advance)
    by_id = {r.instruction: r for fold in per_fold for r in fold}
    return [by_id[i.id] for i in instructions]


def accuracy_table(trials: Sequence[TrialResult], loo: Sequence[LooResult] = (),
                   loo_label: str = "leave-one-out") -> pd.DataFrame:
    """One row per training fraction (mean and 95% CI over its trials) and, if given, a leave-one-out row.

    Columns: ``fraction`` (float; leave-one-out is NaN), ``label``, ``trials``, ``n_train``, ``accuracy``,
    ``accuracy_ci``. The leave-one-out row's CI is over the per-instruction 0/1 outcomes.
    """
    rows = []
    for k in sorted({t.fraction for t in trials}):
        group = [t for t in trials if t.fraction == k]
        s = mean_ci([t.accuracy for t in group])
        rows.append({"fraction": k, "label": f"{k:.1f}", "trials": len(group),
                     "n_train": int(np.mean([t.n_train for t in group])), "accuracy": s.mean,
                     "accuracy_ci": s.half_width})
    if loo:
        s = mean_ci([1.0 if r.correct else 0.0 for r in loo])
        rows.append({"fraction": float("nan"), "label": loo_label, "trials": len(loo),
                     "n_train": len(loo) - 1, "accuracy": s.mean, "accuracy_ci": s.half_width})
    return pd.DataFrame(rows, columns=["fraction", "label", "trials", "n_train", "accuracy", "accuracy_ci"])
