"""The active-learning benchmark's simulation (``benchmarks/active_learning.py``) on small fakes: the uncertainty
order labels what the current model is least confident about, the random order a seeded shuffle, and the
"instructions needed" figure reads the measured curve (the real run is the benchmark, not a test)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def al():
    spec = importlib.util.spec_from_file_location("active_learning", ROOT / "benchmarks" / "active_learning.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # (its dataclasses look their module up)
    spec.loader.exec_module(module)
    return module


class _Phrases:
    def __init__(self, text):
        self.text = text

    def walk(self):
        return [self]


def _instruction(n, scene):
    return SimpleNamespace(id=f"{scene}-{n:02d}", scene=scene, phrases=_Phrases(f"i{n}"),
                           task={"/": [f"constraint:pick(o{n})"]})


class _Model:
    """Grounds an instruction right when an instruction with the same number was labelled; its confidence in an
    instruction is higher the smaller its number (so the least confident are the highest numbers)."""

    def __init__(self, seed):
        self.seed = seed
        self.dcg_ = SimpleNamespace(infer=self._infer)

    def fit(self, examples):
        self.known = {e[0] for e in examples}
        return self

    def _infer(self, phrases, world_model):
        return SimpleNamespace(score=-int(phrases.text[1:]) / 10, nodes={"/": []})

    def ground(self, phrases, world_model):
        n = int(phrases.text[1:])
        return SimpleNamespace(constraints=[f"constraint:pick(c{n})"] if phrases.text in self.known else [])


def _fold(al):
    pool = [_instruction(n, "s1") for n in range(1, 11)]
    test = [_instruction(n, "s2") for n in range(1, 11)]
    complete = {"s1": None, "s2": None}
    matches = {"s1": {}, "s2": {f"c{n}": f"o{n}" for n in range(1, 11)}}
    examples = {i.id: [(i.phrases.text, None, {})] for i in pool}
    return al.Fold(["s2"], pool, test), complete, matches, examples


def test_uncertainty_labels_the_least_confident_after_a_random_start(al):
    fold, complete, matches, examples = _fold(al)
    uncertain = al.run_curve("uncertainty", 0, 0, fold, [2, 5], _Model, complete, matches, examples)
    random = al.run_curve("random", 0, 0, fold, [2, 5], _Model, complete, matches, examples)
    assert uncertain["labelled"][:2] == random["labelled"][:2]  # the same cold start per seed
    rest = uncertain["labelled"][2:]
    unlabelled = sorted({f"s1-{n:02d}" for n in range(1, 11)} - set(uncertain["labelled"][:2]))
    assert rest == sorted(unlabelled, reverse=True)[:3]  # highest numbers: least confident
    assert uncertain["hits"] == [2, 5] and random["hits"] == [2, 5]
    again = al.run_curve("random", 0, 0, fold, [2, 5], _Model, complete, matches, examples)
    assert again["labelled"] == random["labelled"]  # deterministic by seed
    other = al.run_curve("random", 1, 0, fold, [2, 5], _Model, complete, matches, examples)
    assert other["labelled"] != random["labelled"]


def test_summary_reports_what_the_curve_reached(al):
    fold, *_ = _fold(al)
    results = [{"order": "full", "fold": 0, "hits": 10}]
    for seed, (u, r) in enumerate([([5, 9], [5, 7]), ([6, 9], [4, 9])]):
        results.append({"order": "uncertainty", "seed": seed, "fold": 0, "hits": u, "fit_cpu_s": 1, "score_cpu_s": 1})
        results.append({"order": "random", "seed": seed, "fold": 0, "hits": r, "fit_cpu_s": 1, "score_cpu_s": 0})
    summary = al.summarise(results, [fold], [2, 5], 2, {})
    assert summary["full_corpus_accuracy"] == 1.0 and summary["target_accuracy"] == pytest.approx(0.9)
    assert summary["needed_for_90pct_of_full"] == {"uncertainty": [5, 5], "random": [None, 5]}
    # random seed 0: 70% at 5, 100% with the whole pool of 10: 90% at 5 + 5 * (0.9 - 0.7) / 0.3
    assert summary["needed_for_90pct_of_full_interpolated"]["random"] == [pytest.approx(8.3), 5.0]
    assert summary["accuracy"]["random"][0] == [0.5, 0.7]
