"""Each ratio of Table 3 against its measured-cost bound (`lpmtool.experiments.bounds`), measured in one process.

For every corpus instruction (or one scene's): the LPM's configuration (T1), adaptive perception (T2) and
complete perception of its scene (T4), each the median of `--repeats` runs of the pipeline's own ``total_s``;
the SG per phrase on Υ* and Υ (T3, T5: the median of `--repeats` CPU times of `ground`, over the phrases). The
ratios are ratios of the means over instructions, as in Table 3. Adaptive perception runs as the chain does:
pd:6dof deferred, and after grounding the objects the constraints name registered (timed on fresh runs, added
to T2). The bounds come from the costs fitted on
this run's own batches (every unit's fixed cost per call and cost per candidate; the SG's fixed cost per phrase,
per object and per place), printed with them; the symbol-counting SG bound is given for the LPM's
configurations and for the gold ones.

    .venv/bin/python benchmarks/bounds.py                      # the whole corpus, 3 repeats (~3 min)
    .venv/bin/python benchmarks/bounds.py --scene scene05 -r 5
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace


def _cpu_median(call: Callable[[], object], repeats: int) -> float:
    call()
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        call()
        times.append(time.process_time() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="all", help="a scene id, or 'all'")
    parser.add_argument("-r", "--repeats", type=int, default=3)
    parser.add_argument("--models", type=Path, default=None, help="folder with lpm.npz and sg.npz")
    args = parser.parse_args()

    from lpmtool import paths
    from lpmtool.corpus import load_corpus
    from lpmtool.experiments import bounds
    from lpmtool.grounder import constraint_objects
    from lpmtool.models import LanguagePerceptionModel, SymbolGroundingModel
    from lpmtool.perception.pipeline import Pipeline
    from lpmtool.world import get_observation

    models = args.models or paths.models_dir()
    lpm = LanguagePerceptionModel.load(models / "lpm.npz")
    sg = SymbolGroundingModel.load(models / "sg.npz")
    pipeline = Pipeline()
    instructions = [i for i in load_corpus().instructions if args.scene in ("all", i.scene)]
    complete: dict[str, object] = {}
    seg4_of: dict[str, float] = {}
    t4_of: dict[str, float] = {}
    adaptive_models, perception, grounding, gold_sizes = [], [], [], []
    for ins in instructions:
        obs = get_observation(ins.scene)
        if ins.scene not in complete:
            runs = [pipeline.perceive(obs, "complete") for _ in range(args.repeats + 1)][1:]
            complete[ins.scene] = runs[len(runs) // 2]
            t4_of[ins.scene] = statistics.median(w.timings["total_s"] for w in runs)
            seg4_of[ins.scene] = statistics.median(w.timings["segmentation_s"] for w in runs)
        full = complete[ins.scene]
        config = lpm.predict(ins.phrases)
        t1 = _cpu_median(lambda ins=ins: lpm.predict(ins.phrases), args.repeats)
        # adaptive perception as the chain runs it: pd:6dof deferred, then registered for what the constraints name
        runs = [pipeline.perceive(obs, config, defer_6dof=True) for _ in range(args.repeats + 1)][1:]
        adaptive = runs[0]
        adaptive_models += runs
        n = len(list(ins.phrases.walk()))
        t3 = _cpu_median(lambda ins=ins, wm=adaptive: sg.ground(ins.phrases, copy.copy(wm)), args.repeats) / n
        named = constraint_objects([str(c) for c in sg.ground(ins.phrases, copy.copy(adaptive)).constraints])
        pose_s, posed = [], []
        for _ in range(args.repeats):  # each on a fresh run: no preparation reused
            wm = pipeline.perceive(obs, config, defer_6dof=True)
            out = pipeline.pose_objects(wm, named)
            pose_s.append(out.timings.get("deferred_pose_s", 0.0) if out is not wm else 0.0)
            posed = [o.id for o in out.objects if o.has("orientation")]
            adaptive_models.append(out)
        t5 = _cpu_median(lambda ins=ins, wm=full: sg.ground(ins.phrases, copy.copy(wm)), args.repeats) / n
        perception.append(SimpleNamespace(
            scene=ins.scene, configuration=list(config), t1_s=t1,
            t2_s=statistics.median(w.timings["total_s"] for w in runs) + statistics.median(pose_s), posed=posed,
            t4_s=t4_of[ins.scene],
            t2_segmentation_s=statistics.median(w.timings["segmentation_s"] for w in runs),
            t4_segmentation_s=seg4_of[ins.scene]))
        grounding.append(SimpleNamespace(adaptive_objects=len(adaptive.objects), complete_objects=len(full.objects),
                                         t3_phrase_s=t3, t5_phrase_s=t5))
        gold_sizes.append((len(pipeline.perceive(obs, list(ins.root_perceptual)).objects), len(full.objects)))

    def mean(rows: list, key: str) -> float:
        return statistics.mean(getattr(r, key) for r in rows)

    measured = {"sg_ratio": mean(grounding, "t5_phrase_s") / mean(grounding, "t3_phrase_s"),
                "perception_ratio": mean(perception, "t4_s") / statistics.mean(r.t1_s + r.t2_s for r in perception)}
    b = bounds.corpus_bounds(perception, grounding, complete, measured, adaptive_models)
    med = {k: statistics.median(getattr(r, k) for r in perception) * 1e3 for k in ("t1_s", "t2_s", "t4_s")}
    med.update({k: statistics.median(getattr(r, k) for r in grounding) * 1e3 for k in ("t3_phrase_s", "t5_phrase_s")})
    print(f"[{args.scene}: {len(perception)} instructions, {args.repeats} repeats] medians: T1 {med['t1_s']:.2f} ms, "
          f"T2 {med['t2_s']:.1f} ms, T4 {med['t4_s']:.1f} ms, T3 {med['t3_phrase_s']:.3f} ms/phrase, T5 "
          f"{med['t5_phrase_s']:.3f} ms/phrase (T1, T3, T5 CPU time; T2, T4 the pipeline's total_s)")
    print("\n".join(bounds.bounds_markdown(b)))
    print(f"\nsymbol-counting SG bound: {b.sg_symbol_bound:.2f} (LPM's configurations), "
          f"{bounds.sg_bound(gold_sizes):.2f} (gold configurations)")


if __name__ == "__main__":
    main()
