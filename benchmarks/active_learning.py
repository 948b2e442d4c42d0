"""Active learning for the SG model: which instructions should an annotator label first?

A simulated annotator labels the corpus's instructions in some order, the gold Γ^S annotations standing in for
what they would enter (the oracle); after each batch the SG model is retrained on what is labelled so far and
its accuracy is measured on instructions it never saw. Two orders are compared:

- **random**: a seeded shuffle of the pool (several seeds);
- **uncertainty**: the first batch as random (the same shuffle, so each seed's two curves start from the same
  model), then each next batch is the unlabelled instructions the current model is least confident about. The
  confidence is the one the TUI computes for its suggestions (`lpmtool.annotate_core.suggest.confidence`: the
  geometric mean over the phrase nodes of the probability of the best joint assignment, from the DCG's
  log-probability), here of the SG model being trained, grounding each unlabelled instruction in its scene's
  complete world model Υ -- what a model can see of an instruction before anyone has labelled it.

Protocol (the paper's, as `lpmtool eval` runs experiment 3, `lpmtool.experiments.exp3_grounding`): the SG learns
from the gold Γ^S of the training instructions, true ids rewritten to world-model ids, on each scene's complete
Υ and on the instruction's gold-configuration Υ*; it is tested on scenes it never saw (scene folds: the pool of
an instruction's model holds only the other folds' scenes). Accuracy: the root planning constraints on Υ, mapped
back to true ids, equal the gold ones as a set, counted over the 100 instructions (every one is held out once).
"Full corpus" is the model trained on the whole pool of its fold: the same for both orders.

    nice -n 10 .venv/bin/python benchmarks/active_learning.py [--folds 5] [--steps 10,20,40,60]
        [--seeds 3] [--jobs 1] [--figure docs/figures/active_learning.png] [--json FILE]

Cost on the shared 2-core machine: about 10 min of CPU for the defaults (perception of the 10 scenes and of the
100 gold-configuration Υ* first, then ~110 SG fits). Deterministic given the seeds.
"""

from __future__ import annotations

import argparse
import io
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from lpmtool.annotate_core.suggest import confidence  # noqa: E402
from lpmtool.experiments import exp3_grounding as exp3  # noqa: E402

ORDERS = ("uncertainty", "random")


@dataclass
class Fold:
    """One scene fold: the pool an annotator labels (other scenes) and the held-out instructions."""

    held: list[str]
    pool: list[Any]  # instructions, in id order
    test: list[Any]


def prepare(toolkit: Any) -> tuple[list[Any], dict[str, Any], dict[str, dict[str, str]], dict[str, list[tuple]]]:
    """Instructions, complete Υ per scene, its world-model -> true id match, SG examples per instruction."""
    instructions = sorted(toolkit.instructions(), key=lambda i: i.id)
    scenes = sorted({i.scene for i in instructions})
    truths = {s: toolkit.ground_truth(s) for s in scenes}
    complete = {s: toolkit.perceive(toolkit.observation(s), "complete") for s in scenes}
    matches = {s: toolkit.match(complete[s], truths[s]) for s in scenes}
    examples, skipped = exp3.training_examples(instructions, toolkit, complete, truths)
    if skipped:
        print(f"SG training: {skipped} (instruction, world model) pair(s) skipped (a referent not perceived)",
              file=sys.stderr)
    for wm in [*complete.values(), *(e[1] for ex in examples.values() for e in ex)]:
        for obj in wm.objects:  # matched already; the SG reads properties only (and workers get less to unpickle)
            obj.pixels = obj.points = None
    return instructions, complete, matches, examples


def fit(factory: Any, seed: int, labelled: list[Any], examples: dict[str, list[tuple]]) -> Any:
    """The SG model trained on the labelled instructions (in id order: the fit depends on the set, not the
    order it was labelled in)."""
    model = factory(seed)
    model.fit([e for inst in sorted(labelled, key=lambda i: i.id) for e in examples.get(inst.id, [])])
    return model


def correct(model: Any, test: list[Any], complete: dict[str, Any], matches: dict[str, dict[str, str]]) -> int:
    """How many test instructions the model grounds to their gold root constraints on Υ."""
    hits = 0
    for inst in test:
        grounding = model.ground(inst.phrases, complete[inst.scene])
        hits += set(exp3.true_constraints(grounding, matches[inst.scene])) == set(exp3.gold_constraints(inst))
    return hits


def least_confident(model: Any, candidates: list[Any], rank: dict[str, int], k: int,
                    complete: dict[str, Any]) -> list[Any]:
    """The `k` candidates the model is least confident about (ties: the shuffle's order)."""
    scored = []
    for inst in candidates:
        inference = model.dcg_.infer(inst.phrases, complete[inst.scene])
        scored.append((confidence(inference.score, len(inference.nodes)), rank[inst.id], inst))
    scored.sort(key=lambda t: (t[0], t[1]))
    return [inst for _, _, inst in scored[:k]]


def run_curve(order: str, seed: int, fold_index: int, fold: Fold, steps: list[int], factory: Any,
              complete: dict[str, Any], matches: dict[str, dict[str, str]],
              examples: dict[str, list[tuple]]) -> dict[str, Any]:
    """Correct test groundings after each step of one order, one seed, one fold."""
    rng = np.random.default_rng([seed, fold_index])
    shuffled = [fold.pool[j] for j in rng.permutation(len(fold.pool))]
    rank = {inst.id: n for n, inst in enumerate(shuffled)}
    labelled: list[Any] = []
    hits, fit_s, score_s = [], 0.0, 0.0
    model = None
    for k in steps:
        if order == "random" or not labelled:
            labelled = shuffled[:k]
        else:
            t0 = time.process_time()
            chosen = {i.id for i in labelled}
            rest = [i for i in shuffled if i.id not in chosen]
            labelled = labelled + least_confident(model, rest, rank, k - len(labelled), complete)
            score_s += time.process_time() - t0
        t0 = time.process_time()
        model = fit(factory, seed, labelled, examples)
        fit_s += time.process_time() - t0
        hits.append(correct(model, fold.test, complete, matches))
    return {"order": order, "seed": seed, "fold": fold_index, "hits": hits, "labelled": [i.id for i in labelled],
            "fit_cpu_s": round(fit_s, 1), "score_cpu_s": round(score_s, 1)}


def run_full(fold_index: int, fold: Fold, factory: Any, complete: dict[str, Any],
             matches: dict[str, dict[str, str]], examples: dict[str, list[tuple]]) -> dict[str, Any]:
    model = fit(factory, 0, fold.pool, examples)
    return {"order": "full", "fold": fold_index, "hits": correct(model, fold.test, complete, matches)}


def _call(args: tuple) -> dict[str, Any]:
    fn, *rest = args
    return fn(*rest)


def run(folds: int, steps: list[int], seeds: int, jobs: int) -> dict[str, Any]:
    from lpmtool.experiments.toolkit import RealToolkit

    t0 = time.perf_counter()
    toolkit = RealToolkit()
    instructions, complete, matches, examples = prepare(toolkit)
    prepare_s = time.perf_counter() - t0
    factory = toolkit.sg_factory()
    parts = exp3.scene_folds(sorted({i.scene for i in instructions}), folds)
    fold_list = [Fold(held, [i for i in instructions if i.scene not in held], [i for i in instructions
                                                                            if i.scene in held]) for held in parts]
    pool = min(len(f.pool) for f in fold_list)
    steps = sorted({k for k in steps if 0 < k < pool})
    calls = [(run_full, n, f, factory, complete, matches, examples) for n, f in enumerate(fold_list)]
    calls += [(run_curve, order, seed, n, f, steps, factory, complete, matches, examples)
              for seed in range(seeds) for order in ORDERS for n, f in enumerate(fold_list)]
    t1 = time.perf_counter()
    if jobs == 1:
        results = [_call(c) for c in calls]
    else:
        from joblib import Parallel, delayed

        results = Parallel(n_jobs=jobs)(delayed(_call)(c) for c in calls)
    return summarise(results, fold_list, steps, seeds, {"prepare_s": round(prepare_s, 1),
                                                        "curves_wall_s": round(time.perf_counter() - t1, 1)})


def summarise(results: list[dict[str, Any]], folds: list[Fold], steps: list[int], seeds: int,
              timings: dict[str, float]) -> dict[str, Any]:
    n = sum(len(f.test) for f in folds)
    full = sum(r["hits"] for r in results if r["order"] == "full") / n
    curves: dict[str, list[list[float]]] = {}
    for order in ORDERS:
        curves[order] = []
        for seed in range(seeds):
            rows = [r["hits"] for r in results if r["order"] == order and r["seed"] == seed]
            curves[order].append([sum(col) / n for col in zip(*rows, strict=True)])
    cpu = {order: {"fit_cpu_s": round(sum(r["fit_cpu_s"] for r in results if r["order"] == order), 1),
                   "score_cpu_s": round(sum(r["score_cpu_s"] for r in results if r["order"] == order), 1)}
           for order in ORDERS}
    summary = {
        "protocol": {"folds": [f.held for f in folds], "pool_sizes": [len(f.pool) for f in folds],
                     "test_instructions": n, "steps": steps, "seeds": seeds,
                     "accuracy": "root constraints on the complete world model, as a set, vs gold"},
        "full_corpus_accuracy": full,
        "accuracy": curves,
        "cpu": cpu,
        "timings": timings,
        "labelled": [{k: r[k] for k in ("order", "seed", "fold", "labelled")} for r in results if "labelled" in r],
    }
    return {**summary, **crossings(summary)}


def crossings(summary: dict[str, Any]) -> dict[str, Any]:
    """Per seed, the annotated instructions after which the accuracy first reaches 90% of the whole pool's: the
    first measured step (None: not before the whole pool), and a linear interpolation between the measured
    steps (the whole pool being the last point) -- an estimate, the steps being coarse."""
    steps = summary["protocol"]["steps"]
    full = summary["full_corpus_accuracy"]
    target = 0.9 * full
    xs = [*steps, min(summary["protocol"]["pool_sizes"])]

    def measured(curve: list[float]) -> int | None:
        return next((k for k, acc in zip(steps, curve, strict=True) if acc >= target), None)

    def interpolated(curve: list[float]) -> float:
        ys = [*curve, full]
        if ys[0] >= target:
            return float(xs[0])
        for j in range(1, len(xs)):
            (x0, y0), (x1, y1) = (xs[j - 1], ys[j - 1]), (xs[j], ys[j])
            if y1 >= target > y0:
                return round(x0 + (x1 - x0) * (target - y0) / (y1 - y0), 1)
        return float(xs[-1])

    curves = summary["accuracy"]
    return {"target_accuracy": target,
            "needed_for_90pct_of_full": {o: [measured(c) for c in curves[o]] for o in curves},
            "needed_for_90pct_of_full_interpolated": {o: [interpolated(c) for c in curves[o]] for o in curves}}


def plot(summary: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lpmtool.atomic import atomic_write_bytes

    steps = summary["protocol"]["steps"]
    pool = min(summary["protocol"]["pool_sizes"])
    xs = [*steps, pool]
    full = summary["full_corpus_accuracy"]
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
    colours = {"uncertainty": "tab:red", "random": "tab:blue"}
    labels = {"uncertainty": "least confident first", "random": "random order"}
    for order in ORDERS:
        curves = np.array([[*c, full] for c in summary["accuracy"][order]]) * 100
        for c in curves:
            ax.plot(xs, c, color=colours[order], alpha=0.25, lw=0.8)
        ax.plot(xs, np.median(curves, axis=0), color=colours[order], lw=2, marker="o", ms=4,
                label=f"{labels[order]} (median of {len(curves)} seeds)")
    ax.axhline(full * 100, color="0.3", lw=0.8, ls=":", label=f"whole pool: {full:.0%}")
    ax.axhline(summary["target_accuracy"] * 100, color="0.3", lw=0.8, ls="--",
               label=f"90% of it: {summary['target_accuracy']:.0%}")
    ax.set_xlabel(f"annotated instructions (of the {pool} in each fold's pool)")
    ax.set_ylabel("SG accuracy on Υ, held-out scenes (%)")
    ax.set_title(f"Active learning for the SG ({len(summary['protocol']['folds'])} scene folds, 100 instructions)",
                 fontsize=10)
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--folds", type=int, default=5, help="scene folds (10: leave one scene out)")
    ap.add_argument("--steps", default="10,20,40,60", help="numbers of annotated instructions to measure at")
    ap.add_argument("--seeds", type=int, default=3, help="random orders (and uncertainty cold starts)")
    ap.add_argument("--jobs", type=int, default=1, help="processes (the machine is shared: 1 or 2)")
    ap.add_argument("--figure", type=Path, default=ROOT / "docs" / "figures" / "active_learning.png")
    ap.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    ap.add_argument("--from-json", type=Path, default=None,
                    help="redraw the figure and the summary from a run's --json file (no training)")
    args = ap.parse_args(argv)
    try:
        steps = [int(s) for s in args.steps.split(",") if s.strip()]
    except ValueError:
        print(f"active_learning: error: --steps {args.steps!r}: expected numbers separated by commas",
              file=sys.stderr)
        return 2
    if args.seeds < 1 or args.jobs < 1 or not steps:
        print("active_learning: error: --seeds, --jobs and --steps need at least 1", file=sys.stderr)
        return 2
    if args.from_json:
        try:
            summary = json.loads(args.from_json.read_text())
            summary.update(crossings(summary))
        except (OSError, ValueError, KeyError) as exc:
            print(f"active_learning: error: {args.from_json}: not a run's --json file ({exc})", file=sys.stderr)
            return 2
    else:
        cpu0 = time.process_time()
        summary = run(args.folds, steps, args.seeds, args.jobs)
        summary["timings"]["main_process_cpu_s"] = round(time.process_time() - cpu0, 1)
    plot(summary, args.figure)
    text = json.dumps(summary, indent=2)
    if args.json:
        from lpmtool.atomic import atomic_write_text

        atomic_write_text(args.json, text + "\n")
    print(text)
    full, target = summary["full_corpus_accuracy"], summary["target_accuracy"]
    print(f"\nwhole-pool SG accuracy {full:.1%}; 90% of it {target:.1%}", file=sys.stderr)
    for order in ORDERS:
        print(f"{order:>12}: " + "  ".join(f"{k}:{np.median([c[j] for c in summary['accuracy'][order]]):.0%}"
                                           for j, k in enumerate(summary["protocol"]["steps"]))
              + f"  -> needed {summary['needed_for_90pct_of_full'][order]} (interpolated "
              f"{summary['needed_for_90pct_of_full_interpolated'][order]})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
