"""LPM root-level accuracy and timings on the committed corpus.

    .venv/bin/python benchmarks/lpm_accuracy.py                 # LOO over all 100 + 5 random 20 % splits
    .venv/bin/python benchmarks/lpm_accuracy.py --quick         # LOO on every 4th instruction (25 folds)
    .venv/bin/python benchmarks/lpm_accuracy.py --errors        # also print the wrong roots / first wrong node
    .venv/bin/python benchmarks/lpm_accuracy.py --jobs 2        # joblib, only when the machine is idle

Accuracy = exact set match of the predicted root symbols vs `Instruction.root_perceptual`. Timings: mean
training time per fold (`training_time_s_`), mean inference time per instruction (T1, warm).
"""

from __future__ import annotations

import argparse
import gc
import json
import time

import numpy as np
from joblib import Parallel, delayed

from lpmtool.corpus import load_corpus
from lpmtool.models.lpm import LanguagePerceptionModel


def _fold(instructions, train_idx, test_idx, kwargs):
    lpm = LanguagePerceptionModel(**kwargs).fit([instructions[i] for i in train_idx])
    out = []
    for i in test_idx:
        ins = instructions[i]
        gc.disable()
        t0 = time.perf_counter()
        inf = lpm.infer(ins.phrases)
        dt = time.perf_counter() - t0
        gc.enable()
        gold_nodes = ins.perceptual
        wrong = [a for a in ins.phrases.addresses() if sorted(inf.nodes[a]) != sorted(gold_nodes.get(a, []))]
        out.append({"i": i, "ok": sorted(inf.root) == sorted(ins.root_perceptual), "pred": sorted(inf.root),
                    "gold": sorted(ins.root_perceptual), "t1": dt, "wrong_nodes": wrong,
                    "node_pred": {a: sorted(inf.nodes[a]) for a in wrong},
                    "node_gold": {a: sorted(gold_nodes.get(a, [])) for a in wrong}})
    return lpm.training_time_s_, len(train_idx), out


def run(instructions, folds, kwargs, jobs):
    res = Parallel(n_jobs=jobs)(delayed(_fold)(instructions, tr, te, kwargs) for tr, te in folds)
    trains = [r[0] for r in res]
    items = [o for r in res for o in r[2]]
    return {"accuracy": float(np.mean([o["ok"] for o in items])), "n_test": len(items),
            "train_s_mean": float(np.mean(trains)), "train_s_max": float(np.max(trains)),
            "n_train_mean": float(np.mean([r[1] for r in res])),
            "t1_ms_mean": 1000 * float(np.mean([o["t1"] for o in items])),
            "t1_ms_median": 1000 * float(np.median([o["t1"] for o in items]))}, items


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="LOO on every 4th instruction only")
    ap.add_argument("--errors", action="store_true")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--splits", type=int, default=5)
    ap.add_argument("--beam", type=int, default=4)
    ap.add_argument("--C", type=float, default=None)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    kwargs = {"beam_width": args.beam}
    if args.C is not None:
        kwargs["C"] = args.C
    ins = load_corpus().instructions
    n = len(ins)
    everything = list(range(n))
    test = everything[::4] if args.quick else everything
    loo = [([j for j in everything if j != i], [i]) for i in test]
    rng = np.random.default_rng(0)
    splits = []
    for _ in range(args.splits):
        perm = rng.permutation(n)
        k = n // 5
        splits.append((sorted(perm[:k].tolist()), sorted(perm[k:].tolist())))
    t0 = time.perf_counter()
    report = {}
    report["loo"], loo_items = run(ins, loo, kwargs, args.jobs)
    report["train20"], s_items = run(ins, splits, kwargs, args.jobs)
    report["wall_s"] = time.perf_counter() - t0
    if args.errors:
        for name, items in (("LOO", loo_items), ("20%", s_items[: n])):
            print(f"--- {name} errors")
            for o in items:
                if not o["ok"]:
                    print(ins[o["i"]].text)
                    print("   pred", o["pred"], "\n   gold", o["gold"])
                    for a in o["wrong_nodes"][-2:]:
                        print("   ", a, "pred", o["node_pred"][a], "gold", o["node_gold"][a])
    print(json.dumps(report, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
