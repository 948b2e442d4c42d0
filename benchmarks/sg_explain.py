"""Why the SG model scores a candidate as it does: each candidate token's weight, phrase by phrase.

Grounds an instruction with the production models (`Grounder`), then, for each object phrase (or the one given
by `--phrase`), rebuilds the candidate token rows the SG scored under the children's inferred groundings and
prints, for the chosen candidates, the log-odds and the tokens that weigh most (a token's weight is the sum of
the factor's weights of its conjunctions with the phrase's tokens; unnamed tokens are printed in hex). A
developer's tool: it is how the SG features 8 changes were found ("the box": order tokens learned elsewhere).

    .venv/bin/python benchmarks/sg_explain.py scene01 "pick up the box" --objects c7,c9 [--complete | --truth]
        [--phrase /0/2] [--models DIR] [--top 12]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("text")
    ap.add_argument("--objects", required=True, help="comma-separated world-model ids, e.g. c7,c9")
    ap.add_argument("--complete", action="store_true")
    ap.add_argument("--truth", action="store_true", help="on the world model perfect perception would give "
                    "(`generalization.truth_world_model`, evaluation only; ids are the true ids)")
    ap.add_argument("--phrase", default=None, help="one phrase address (default: every NP)")
    ap.add_argument("--models", type=Path, default=None)
    ap.add_argument("--top", type=int, default=12)
    args = ap.parse_args()
    from lpmtool.dcg import hashing
    from lpmtool.dcg.hashing import PAD, mix
    from lpmtool.grounder import Grounder
    from lpmtool.models.sg import world_model_space

    g = Grounder(args.models)
    if args.truth:
        from lpmtool.experiments.generalization import truth_world_model

        wm = truth_world_model(args.scene)  # its ids are the true ids
        r = g.ground_world(args.text, wm, complete=True, true_ids=lambda w, _t: {o.id: o.id for o in w.objects})
        r.mode = "truth"
    else:
        from lpmtool.evaluation.matching import TrueIds

        r = g.ground(args.scene, args.text, complete=args.complete, true_ids=TrueIds())
    print(f"{r.mode}: {r.status} {r.constraints} {r.message or ''}")
    dcg = g.sg.dcg_
    space = world_model_space(r.world_model)
    space.begin_inference()
    names = list(space.names)
    rev = {v: k for k, v in hashing._cache.items()}
    factor = dcg.factor_
    for p in r.phrases.walk():
        if p.type != "NP" or (args.phrase and p.address != args.phrase):
            continue
        static, ok, _ = dcg._static_plain(space, p)
        children = [space.indices(list(r.nodes.get(c.address, []))) for c in p.children]
        (lexical, structural), rows = dcg._rows(space, p, static, ok, children)
        split = static.shape[1]
        print(f"== {p.address} {p.text!r}: grounded to {r.nodes.get(p.address, [])}")
        for oid in args.objects.split(","):
            if f"object:{oid}" not in names:
                sys.exit(f"sg_explain: {oid} is not in the {r.mode} world model (it has {', '.join(r.world_model.ids)})")
            i = names.index(f"object:{oid}")
            parts = []
            for j, t in enumerate(rows[i]):
                if t == PAD:
                    continue
                ptoks = lexical if j < split else structural
                w = float(factor.weights(mix(ptoks[:, None], np.array([[t]], dtype=np.uint64))).sum())
                parts.append((rev.get(int(t), hex(int(t))), w))
            total = factor.intercept_ + sum(w for _, w in parts)
            print(f"   {oid} ({r.true_id(oid)}): log-odds {float(np.ravel(total)[0]):+.2f} (without the engine's "
                  "'asked' column)")
            for name, w in sorted(parts, key=lambda kw: -abs(kw[1]))[:args.top]:
                print(f"      {w:+.2f}  {name}")


if __name__ == "__main__":
    main()
