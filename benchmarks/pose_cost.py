"""What model-based pd:6dof costs: T4 / (T1 + T2) with the registration and with the upright-box pose it replaced.

    .venv/bin/python benchmarks/pose_cost.py [--repeats 3]

For the 100 corpus instructions: T1 (LPM inference), T2 (adaptive perception under the LPM's symbols) and T4
(complete perception of the instruction's scene), each the median of `--repeats` runs after a warm-up, in one
process, sequentially; reported as the ratio of the means T4 / (T1 + T2) (Table 2's speed-up), once with the
registration (`Pose6Detector` as shipped) and once with the box pose (the same detector without points, what
``pd:6dof`` was before). Also: the mean number of objects that get ``pd:6dof`` in Υ (every candidate) and in Υ*
(the instruction's referents, when the LPM asks for a pose), whose ratio bounds the speed-up as the pose's
per-object cost grows: T4 / (T1 + T2) -> N_Υ / N_Υ* when registration dominates both.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from lpmtool.corpus import load_corpus  # noqa: E402
from lpmtool.grounder import Grounder  # noqa: E402
from lpmtool.language import parse_phrases  # noqa: E402
from lpmtool.world import get_observation  # noqa: E402


def measure(grounder, instructions, repeats: int) -> dict:
    pipe, lpm = grounder.pipeline, grounder.lpm
    t1, t2, t4, n_all, n_star = [], [], [], [], []
    complete_cache: dict[str, float] = {}
    for ins in instructions:
        obs = get_observation(ins.scene)
        phrases = parse_phrases(ins.text)
        runs = []
        for _ in range(repeats):
            started = time.perf_counter()
            symbols = lpm.infer(phrases).root
            runs.append(time.perf_counter() - started)
        t1.append(float(np.median(runs)))
        runs, wm = [], None
        for _ in range(repeats):
            wm = pipe.perceive(obs, symbols) if symbols else None
            runs.append(wm.timings["total_s"] if wm else 0.0)
        t2.append(float(np.median(runs)))
        n_star.append(sum(1 for o in wm.objects if o.has("orientation")) if wm else 0)
        if ins.scene not in complete_cache:
            runs = [pipe.perceive(obs, "complete").timings["total_s"] for _ in range(repeats)]
            complete_cache[ins.scene] = float(np.median(runs))
            n_all.append(pipe.perceive(obs, "complete").candidates)
        t4.append(complete_cache[ins.scene])
    t1, t2, t4 = (np.array(v) for v in (t1, t2, t4))
    return {"t1_ms": 1e3 * t1.mean(), "t2_ms": 1e3 * t2.mean(), "t4_ms": 1e3 * t4.mean(),
            "ratio": float(t4.mean() / (t1.mean() + t2.mean())), "n_6dof_complete": float(np.mean(n_all)),
            "n_6dof_adaptive": float(np.mean(n_star))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    instructions = list(load_corpus().instructions)
    grounder = Grounder()
    grounder.ground(instructions[0].scene, instructions[0].text)  # warm-up
    registered = grounder.pipeline.pose6
    box_only = type(registered)()

    def box_pose(boxes, points=None, hints=None):
        return box_only(boxes)

    hints = grounder.pipeline._pose_hints
    results = {}
    for name, detector in (("box pose (before)", box_pose), ("registration (after)", registered)):
        grounder.pipeline.pose6 = detector
        # the box pose needs no label or geometry to choose a model
        grounder.pipeline._pose_hints = hints if detector is registered else (lambda run, cs: [{}] * len(cs))
        measure(grounder, instructions[:5], 1)  # warm-up of this variant
        results[name] = r = measure(grounder, instructions, args.repeats)
        print(f"{name:22s} T1 {r['t1_ms']:.1f} ms  T2 {r['t2_ms']:.1f} ms  T4 {r['t4_ms']:.1f} ms  "
              f"T4/(T1+T2) {r['ratio']:.2f}", flush=True)
    r = results["registration (after)"]
    print(f"pd:6dof objects: {r['n_6dof_complete']:.1f} per scene in Υ, {r['n_6dof_adaptive']:.2f} per instruction "
          f"in Υ*: bound N_Υ/N_Υ* = {r['n_6dof_complete'] / max(r['n_6dof_adaptive'], 1e-9):.1f}")


if __name__ == "__main__":
    main()
