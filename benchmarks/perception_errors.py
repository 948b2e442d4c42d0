"""Which perceived objects have a wrong colour, geometry, label or region, on the generated benchmark scenes.

Complete perception of each scene of the generalization benchmark's corpus (`generated_corpus("bench")`, scenes
no model trained on); each world-model object is matched to its true object by the perception evaluator
(`match_objects`, evaluation only) and every discrete property that differs from the truth is listed. This is
what the generalization benchmark's *perfect perception* column isolates: the errors of the pixels, not of the
words.

    .venv/bin/python benchmarks/perception_errors.py [--bench-scenes 30] [--corpus]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

PROPERTIES = ("color", "geometry", "label", "region")


def _true_value(obj, prop: str) -> str:
    return (obj.label or obj.kind) if prop == "label" else getattr(obj, prop)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bench-scenes", type=int, default=30)
    ap.add_argument("--corpus", action="store_true", help="the shipped corpus scenes instead of the benchmark's")
    args = ap.parse_args()
    from lpmtool import world
    from lpmtool.evaluation.perception import match_objects
    from lpmtool.perception import Pipeline

    if args.corpus:
        specs = [world.load_spec(s) for s in world.list_scenes()]
    else:
        from lpmtool.corpus.generated import generated_corpus

        corpus = generated_corpus("bench", n_scenes=args.bench_scenes)
        specs = [world.load_spec(corpus.scene_spec(s)) for s in sorted({i.scene for i in corpus.instructions})]
    pipeline = Pipeline()
    wrong = matched = 0
    per_property = dict.fromkeys(PROPERTIES, 0)
    for spec in specs:
        wm = pipeline.perceive(world.get_observation(spec), "complete")
        truth = world.get_ground_truth(spec)
        for cid, tid in sorted(match_objects(wm, truth).items()):
            o, t = wm.object(cid), truth.object(tid)
            matched += 1
            diffs = [f"{p} {o.get(p)} (true {_true_value(t, p)})" for p in PROPERTIES
                     if o.get(p) != _true_value(t, p)]
            for p in PROPERTIES:
                per_property[p] += o.get(p) != _true_value(t, p)
            if diffs:
                wrong += 1
                print(f"{truth.scene_id} {cid} = {tid} ({t.kind}): " + ", ".join(diffs))
    print(f"{wrong} of {matched} matched objects have a wrong property, over {len(specs)} scenes ("
          + ", ".join(f"{p} {n}" for p, n in per_property.items()) + ")")


if __name__ == "__main__":
    main()
