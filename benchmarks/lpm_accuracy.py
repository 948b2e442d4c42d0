"""LPM root-level accuracy and timings on the committed corpus, in experiment 1's protocol.

    .venv/bin/python benchmarks/lpm_accuracy.py                   # 15 trials at 20 % + leave-one-out (100 folds)
    .venv/bin/python benchmarks/lpm_accuracy.py --fractions 0.2 0.5 0.9 --no-loo
    .venv/bin/python benchmarks/lpm_accuracy.py --quick           # LOO on every 4th instruction (25 folds)
    .venv/bin/python benchmarks/lpm_accuracy.py --errors          # also count the missed / added root symbols
    .venv/bin/python benchmarks/lpm_accuracy.py --jobs 2          # joblib processes (same results, any --jobs)
    .venv/bin/python benchmarks/lpm_accuracy.py --space paper     # the paper's 124 symbols (`lpmtool eval`'s
                                                                  # paper124/: gold re-made by the annotator)

The trials are exactly `lpmtool eval`'s (`exp1_lpm_accuracy.make_splits`: per fraction k and trial t a fresh
sample of round(k·N) instructions from `SeedSequence([seed, fraction index, t])`, the model seeded with the
split's seed; tested on the rest). The fraction index is the position in `PAPER_FRACTIONS` (0.2 -> 0), so a
trial here is the same draw as in the default `lpmtool eval` run whichever fractions are asked for.

Accuracy = exact set match of the predicted root symbols vs `Instruction.root_perceptual`; per fraction the mean
over trials and its 95 % CI (Student t, as the paper). Timings: mean training time per model
(`training_time_s_`, wall clock, noisy on a shared machine), mean inference time per instruction (T1).
"""

from __future__ import annotations

import argparse
import gc
import json
import time
from collections import Counter

import numpy as np
from joblib import Parallel, delayed

from lpmtool.corpus import load_corpus
from lpmtool.experiments.exp1_lpm_accuracy import PAPER_FRACTIONS, make_splits
from lpmtool.experiments.stats import mean_ci
from lpmtool.models.lpm import LanguagePerceptionModel


def _fold(instructions, train_idx, test_idx, kwargs, seed):
    """Fit on `train_idx`, predict `test_idx`; per test instruction the root verdict, symbols and T1."""
    t_cpu = time.process_time()
    lpm = LanguagePerceptionModel(random_state=seed, **kwargs).fit([instructions[i] for i in train_idx])
    cpu = time.process_time() - t_cpu
    out = []
    for i in test_idx:
        ins = instructions[i]
        gc.disable()
        t0 = time.perf_counter()
        root = lpm.predict(ins.phrases)
        dt = time.perf_counter() - t0
        gc.enable()
        out.append({"i": i, "ok": set(root) == set(ins.root_perceptual), "pred": sorted(root),
                    "gold": sorted(ins.root_perceptual), "t1": dt})
    return {"train_s": lpm.training_time_s_, "train_cpu_s": cpu, "n_train": len(train_idx), "items": out}


def _summary(folds: list[dict]) -> dict:
    items = [o for f in folds for o in f["items"]]
    return {"n_models": len(folds), "n_test": len(items),
            "n_train_mean": float(np.mean([f["n_train"] for f in folds])),
            "train_s_mean": float(np.mean([f["train_s"] for f in folds])),
            "train_cpu_s_mean": float(np.mean([f["train_cpu_s"] for f in folds])),
            "t1_ms_mean": 1000 * float(np.mean([o["t1"] for o in items]))}


def run_fractions(instructions, fractions, trials, seed, kwargs, jobs) -> tuple[dict, list[dict]]:
    """Experiment 1's sweep at the given fractions: {fraction: summary with mean accuracy and CI}."""
    splits = []
    for k in fractions:
        fi = PAPER_FRACTIONS.index(k) if k in PAPER_FRACTIONS else None
        if fi is None:
            raise SystemExit(f"fraction {k} is not one of experiment 1's {PAPER_FRACTIONS}")
        # make_splits numbers fractions by position: draw the whole grid up to k and keep k's trials
        grid = make_splits(len(instructions), PAPER_FRACTIONS[:fi + 1], trials, seed)
        splits += [s for s in grid if s.fraction == float(k)]
    res = Parallel(n_jobs=jobs)(delayed(_fold)(instructions, s.train, s.test, kwargs, s.seed) for s in splits)
    report = {}
    for k in fractions:
        group = [r for s, r in zip(splits, res, strict=True) if s.fraction == float(k)]
        acc = mean_ci([float(np.mean([o["ok"] for o in r["items"]])) for r in group])
        report[f"{k:.1f}"] = {"accuracy": acc.mean, "ci95": acc.half_width, **_summary(group)}
    return report, [o for r in res for o in r["items"]]


def run_loo(instructions, test, seed, kwargs, jobs) -> tuple[dict, list[dict]]:
    """Leave-one-out: one model per held-out instruction, trained on all the others."""
    n = len(instructions)
    res = Parallel(n_jobs=jobs)(delayed(_fold)(instructions, [j for j in range(n) if j != i], [i], kwargs, seed)
                                for i in test)
    items = [o for r in res for o in r["items"]]
    return {"accuracy": float(np.mean([o["ok"] for o in items])), **_summary(res)}, items


def print_errors(name: str, instructions, items: list[dict]) -> None:
    """The missed and added root symbols over the wrong predictions, most frequent first."""
    missed, added = Counter(), Counter()
    for o in items:
        if not o["ok"]:
            missed.update(set(o["gold"]) - set(o["pred"]))
            added.update(set(o["pred"]) - set(o["gold"]))
    wrong = sum(not o["ok"] for o in items)
    print(f"--- {name}: {wrong} wrong of {len(items)}")
    print("   missed:", missed.most_common(12))
    print("   added: ", added.most_common(12))
    seen = set()
    for o in items:
        if not o["ok"] and o["i"] not in seen and len(seen) < 15:
            seen.add(o["i"])
            print("  ", instructions[o["i"]].text, "\n      pred", o["pred"], "\n      gold", o["gold"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fractions", type=float, nargs="*", default=[0.2])
    ap.add_argument("--trials", type=int, default=15)
    ap.add_argument("--seed", type=int, default=0, help="lpmtool eval's --seed (default 0)")
    ap.add_argument("--no-loo", action="store_true")
    ap.add_argument("--quick", action="store_true", help="LOO on every 4th instruction only")
    ap.add_argument("--errors", action="store_true")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--beam", type=int, default=4)
    ap.add_argument("--C", type=float, default=None)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--space", choices=("full", "paper"), default="full",
                    help="perceptual space: full (160 symbols, the corpus's gold) or paper (124)")
    args = ap.parse_args()
    kwargs = {"beam_width": args.beam, "space": args.space}
    if args.C is not None:
        kwargs["C"] = args.C
    ins = load_corpus().instructions
    if args.space != "full":  # as `RealToolkit(space=...)`: the gold node maps re-made in that space
        from lpmtool.experiments.toolkit import in_space
        from lpmtool.world import get_ground_truth

        ins = in_space(ins, args.space, get_ground_truth)
    t0 = time.perf_counter()
    report: dict = {}
    fractions = [round(k, 6) for k in args.fractions]
    if fractions:
        report["fractions"], f_items = run_fractions(ins, fractions, args.trials, args.seed, kwargs, args.jobs)
        if args.errors:
            print_errors(f"fractions {fractions}", ins, f_items)
    if not args.no_loo:
        test = list(range(len(ins)))[::4] if args.quick else list(range(len(ins)))
        report["loo"], l_items = run_loo(ins, test, args.seed, kwargs, args.jobs)
        if args.errors:
            print_errors("leave-one-out", ins, l_items)
    report["wall_s"] = time.perf_counter() - t0
    print(json.dumps(report, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
