"""SG accuracy and per-phrase time on the complete Υ and the adaptive Υ* (gold root Γ^P configuration).

    .venv/bin/python benchmarks/sg_accuracy.py [--folds 10] [--scenes] [--errors] [--seed 0]

k-fold over instructions (``--scenes``: leave-one-scene-out). Training: `sg_examples(..., sg_world="both")`
of the training instructions; test: each held-out instruction grounded on its scene's Υ and on its Υ*; correct
when the root planning constraints, mapped to true ids by `world_to_true`, equal the gold root constraints.
World models and their matches are perceived once per process (and cached in /tmp between runs).
"""

from __future__ import annotations

import argparse
import pickle
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from lpmtool.corpus import load_corpus  # noqa: E402
from lpmtool.models.sg import SymbolGroundingModel  # noqa: E402
from lpmtool.symbols import parse_task_symbol  # noqa: E402
from lpmtool.training import to_world_ids, world_to_true  # noqa: E402

CACHE = Path("/tmp/lpmtool_sg_accuracy_cache.pkl")


def perceive_all(instructions):
    """scene -> (Υ, match), instruction id -> (Υ*, match)."""
    if CACHE.exists():
        with CACHE.open("rb") as f:
            cached = pickle.load(f)
        if cached.get("ids") == [i.id for i in instructions]:
            return cached["complete"], cached["adaptive"]
    from lpmtool.perception import Pipeline
    from lpmtool.world import get_observation

    pipe = Pipeline()
    complete, adaptive = {}, {}
    for ins in instructions:
        obs = get_observation(ins.scene)
        if ins.scene not in complete:
            wm = pipe.perceive(obs, "complete")
            complete[ins.scene] = (wm, world_to_true(wm, ins.scene))
        wm = pipe.perceive(obs, ins.root_perceptual)
        adaptive[ins.id] = (wm, world_to_true(wm, ins.scene))
    for wm, _ in [*complete.values(), *adaptive.values()]:
        for o in wm.objects:
            o.pixels = o.points = None
    with CACHE.open("wb") as f:
        pickle.dump({"ids": [i.id for i in instructions], "complete": complete, "adaptive": adaptive}, f)
    return complete, adaptive


def example(ins, wm, match):
    return ins.phrases, wm, to_world_ids(ins.task, {t: c for c, t in match.items()})


def rename(symbol, match):
    sym = parse_task_symbol(symbol)
    if not sym.objects:
        return symbol
    if sym.kind == "object":
        return f"object:{match.get(sym.value, '?')}"
    if sym.value == "pick":
        return f"constraint:pick({match.get(sym.args[0], '?')})"
    a, r, b = sym.args
    return f"constraint:place({match.get(a, '?')},{r},{match.get(b, '?')})"


def print_node_errors(ins, g, match):
    for p in ins.phrases.bottom_up():
        got = sorted(rename(s, match) for s in g.nodes.get(p.address, []))
        gold = sorted(ins.task.get(p.address, []))
        if got != gold:
            words = " ".join(w for w, _ in p.words)
            print(f"        {p.address} {p.type} [{words}] / {[c.type for c in p.children]}: "
                  f"gold {gold} got {got}")


def gold_root(ins):
    return sorted(s for s in ins.task.get("/", []) if s.startswith("constraint:"))


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--folds", type=int, default=10)
    ap.add_argument("--scenes", action="store_true", help="leave-one-scene-out instead of k-fold")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--C", type=float, default=1.0)
    ap.add_argument("--errors", action="store_true", help="print the failing instructions")
    ap.add_argument("--nodes", action="store_true", help="with --errors: the wrong nodes, bottom-up")
    ap.add_argument("--max-folds", type=int, default=None, help="run only the first N folds")
    args = ap.parse_args(argv)

    ins = load_corpus().instructions
    t0 = time.perf_counter()
    complete, adaptive = perceive_all(ins)
    print(f"perception (or cache): {time.perf_counter() - t0:.1f} s", flush=True)
    if args.scenes:
        scenes = sorted({i.scene for i in ins})
        folds = [[k for k, i in enumerate(ins) if i.scene == s] for s in scenes]
    else:
        order = np.random.default_rng(args.seed).permutation(len(ins))
        folds = [sorted(f.tolist()) for f in np.array_split(order, args.folds)]
    if args.max_folds:
        folds = folds[:args.max_folds]
    ok = {"complete": [], "adaptive": []}
    times = {"complete": [], "adaptive": []}
    fit_s = []
    errors = Counter()
    for fold in folds:
        held = set(fold)
        train = []
        for k, i in enumerate(ins):
            if k in held:
                continue
            train.append(example(i, *complete[i.scene]))
            train.append(example(i, *adaptive[i.id]))
        t = time.perf_counter()
        sg = SymbolGroundingModel(C=args.C, random_state=args.seed).fit(train)
        fit_s.append(time.perf_counter() - t)
        for k in fold:
            i = ins[k]
            for mode, (wm, match) in (("complete", complete[i.scene]), ("adaptive", adaptive[i.id])):
                g = sg.ground(i.phrases, wm)
                got = sorted(rename(c, match) for c in g.constraints)
                good = got == gold_root(i)
                ok[mode].append(good)
                times[mode].append(float(np.median(g.timings["per_phrase_s"])))
                if not good:
                    errors[mode] += 1
                    if args.errors:
                        print(f"  [{mode[:4]}] {i.id} {i.text!r}\n      gold {gold_root(i)}\n      got  {got}")
                    if args.nodes:
                        print_node_errors(i, g, match)
        print(f"fold done: complete {np.mean(ok['complete']):.3f} adaptive {np.mean(ok['adaptive']):.3f} "
              f"(n={len(ok['complete'])}, fit {fit_s[-1]:.1f} s)", flush=True)
    t5, t3 = np.mean(times["complete"]) * 1e3, np.mean(times["adaptive"]) * 1e3
    kind = "leave-one-scene-out" if args.scenes else f"{args.folds}-fold over instructions"
    print(f"SG accuracy ({kind}, n={len(ok['complete'])}): complete Υ {np.mean(ok['complete']):.3f}, "
          f"adaptive Υ* {np.mean(ok['adaptive']):.3f}")
    print(f"per phrase (mean of per-instruction medians): Υ {t5:.2f} ms, Υ* {t3:.2f} ms, ratio {t5 / t3:.2f}")
    print(f"fit: mean {np.mean(fit_s):.1f} s")


if __name__ == "__main__":
    main()
