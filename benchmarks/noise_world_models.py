"""Which perceived properties of the referents change under a depth-noise model, instruction by instruction.

    .venv/bin/python benchmarks/noise_world_models.py [--noise kinect] [--seed 0] [--space paper] [--all]

For every corpus instruction, its scene is perceived under the instruction's gold root configuration (Υ*) on the
exact render and on the render through `lpmtool.world.noise.apply_noise`; both world models are matched to the
ground truth (`match_objects`), and each true object's colour, geometry, label and region are compared, as is
whether it is in Υ* at all. Printed: the instructions whose Υ* changed (``*`` marks an object the gold groundings
name), then the count of changes per property. Ground truth is read here to score perception, never by it.
This is how the SG's collapse under Kinect noise was traced to the geometry of small cubes (docs/PERCEPTION.md).
"""

from __future__ import annotations

import argparse
import re
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

PROPERTIES = ("color", "geometry", "label", "region")


def by_true_id(world_model, ground_truth) -> dict[str, dict]:
    from lpmtool.evaluation.matching import match_objects

    match = match_objects(world_model, ground_truth)
    return {match.get(o.id, "?" + o.id): {k: o.properties.get(k) for k in PROPERTIES} for o in world_model.objects}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--noise", default="kinect")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--space", default="paper", help="perceptual space (paper: the paper protocol's)")
    ap.add_argument("--all", action="store_true", help="also list changes of objects no grounding names")
    args = ap.parse_args(argv)

    from lpmtool.experiments.toolkit import RealToolkit
    from lpmtool.world.noise import apply_noise

    toolkit = RealToolkit(space=args.space)
    frames: dict[str, tuple] = {}
    counts: Counter = Counter()
    changed = 0
    instructions = toolkit.instructions()
    for ins in instructions:
        if ins.scene not in frames:
            clean = toolkit.observation(ins.scene)
            frames[ins.scene] = (clean, apply_noise(clean, args.noise, args.seed), toolkit.ground_truth(ins.scene))
        clean, noisy, truth = frames[ins.scene]
        a = by_true_id(toolkit.perceive(clean, list(ins.root_perceptual)), truth)
        b = by_true_id(toolkit.perceive(noisy, list(ins.root_perceptual)), truth)
        named = {o for syms in ins.task.values() for s in syms for o in re.findall(r"\bo\d+\b", s)}
        lines = []
        for tid in sorted(set(a) | set(b)):
            mark = "*" if tid in named else ""
            if tid not in a or tid not in b:
                counts["in one Υ* only"] += 1
                lines.append(f"{tid}{mark}: only in the {'clean' if tid in a else 'noisy'} Υ*")
                continue
            for k in PROPERTIES:
                if a[tid][k] != b[tid][k]:
                    counts[k] += 1
                    if mark or args.all:
                        lines.append(f"{tid}{mark}: {k} {a[tid][k]} -> {b[tid][k]}")
        if lines:
            changed += 1
            print(f"{ins.id} {ins.text!r}")
            for line in lines:
                print(f"    {line}")
    print(f"\n{changed} of {len(instructions)} instructions have a different Υ* under {args.noise} (seed {args.seed}); "
          "changes: " + ", ".join(f"{k} {v}" for k, v in counts.most_common()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
