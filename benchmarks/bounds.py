"""Each ratio of Table 3 against its bound on the corpus (`lpmtool.experiments.bounds`), measured in one process.

For every corpus instruction (or one scene's): the LPM's configuration (T1), adaptive perception (T2) and
complete perception of its scene (T4), each the median of `--repeats` runs of the pipeline's own ``total_s``;
the SG per phrase on Υ* and Υ (T3, T5: the median of `--repeats` CPU times of `ground`, over the phrases). The
ratios are ratios of the means over instructions, as in Table 3; the SG bound is given for the LPM's
configurations and for the gold ones.

    .venv/bin/python benchmarks/bounds.py                      # the whole corpus, 3 repeats (~3 min)
    .venv/bin/python benchmarks/bounds.py --scene scene05 -r 5
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from pathlib import Path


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
    parser.add_argument("--models", type=Path, default=None, help="folder with lpm.joblib and sg.joblib")
    args = parser.parse_args()

    from lpmtool import paths
    from lpmtool.corpus import load_corpus
    from lpmtool.experiments import bounds
    from lpmtool.models import LanguagePerceptionModel, SymbolGroundingModel
    from lpmtool.perception.pipeline import Pipeline
    from lpmtool.world import get_observation

    models = args.models or paths.models_dir()
    lpm = LanguagePerceptionModel.load(models / "lpm.joblib")
    sg = SymbolGroundingModel.load(models / "sg.joblib")
    pipeline = Pipeline()
    instructions = [i for i in load_corpus().instructions if args.scene in ("all", i.scene)]
    complete: dict[str, object] = {}
    t4_of: dict[str, float] = {}
    rows = []
    for ins in instructions:
        obs = get_observation(ins.scene)
        if ins.scene not in complete:
            runs = [pipeline.perceive(obs, "complete") for _ in range(args.repeats + 1)][1:]
            complete[ins.scene] = runs[len(runs) // 2]
            t4_of[ins.scene] = statistics.median(w.timings["total_s"] for w in runs)
        full = complete[ins.scene]
        config = lpm.predict(ins.phrases)
        t1 = _cpu_median(lambda ins=ins: lpm.predict(ins.phrases), args.repeats)
        runs = [pipeline.perceive(obs, config) for _ in range(args.repeats + 1)][1:]
        adaptive = runs[0]
        t2 = statistics.median(w.timings["total_s"] for w in runs)
        gold_wm = pipeline.perceive(obs, list(ins.root_perceptual))
        n = len(list(ins.phrases.walk()))
        t3 = _cpu_median(lambda ins=ins, wm=adaptive: sg.ground(ins.phrases, wm), args.repeats) / n
        t5 = _cpu_median(lambda ins=ins, wm=full: sg.ground(ins.phrases, wm), args.repeats) / n
        rows.append({"scene": ins.scene, "config": config, "t1": t1, "t2": t2, "t4": t4_of[ins.scene],
                     "t3": t3, "t5": t5, "a": len(adaptive.objects), "g": len(gold_wm.objects),
                     "c": len(full.objects), "share": bounds.needed_share(config, full)})

    def mean(key: str) -> float:
        return statistics.mean(r[key] for r in rows)

    sg_ratio = mean("t5") / mean("t3")
    sg_bound = bounds.sg_bound((r["a"], r["c"]) for r in rows)
    sg_bound_gold = bounds.sg_bound((r["g"], r["c"]) for r in rows)
    p_ratio = mean("t4") / statistics.mean(r["t1"] + r["t2"] for r in rows)
    p_bound = mean("t4") / statistics.mean(r["share"] * r["t4"] for r in rows)
    med = {k: statistics.median(r[k] for r in rows) * 1e3 for k in ("t1", "t2", "t3", "t4", "t5")}
    print(f"[{args.scene}: {len(rows)} instructions, {args.repeats} repeats] medians: T1 {med['t1']:.2f} ms, "
          f"T2 {med['t2']:.1f} ms, T4 {med['t4']:.1f} ms, T3 {med['t3']:.3f} ms/phrase, T5 {med['t5']:.3f} "
          "ms/phrase (T1, T3, T5 CPU time; T2, T4 the pipeline's total_s)")
    print(f"SG T5/T3 (ratio of means) {sg_ratio:.2f} | bound {sg_bound:.2f} (LPM's configurations; gold: "
          f"{sg_bound_gold:.2f}) | fraction {sg_ratio / sg_bound:.2f}")
    print(f"perception T4/(T1+T2) {p_ratio:.2f} | bound {p_bound:.2f} | fraction {p_ratio / p_bound:.2f}")


if __name__ == "__main__":
    main()
