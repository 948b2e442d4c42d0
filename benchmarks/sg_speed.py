"""Inference speed of the DCG models: T1 (LPM per instruction) and T3 / T5 (SG per phrase on Υ* / Υ).

CPU time (`time.process_time`), not wall clock: the machine is shared, and CPU time of one single-threaded call
is what the engine costs. Each figure is the median over `--repeats` calls after two warm-up calls, per
instruction; the summary gives the median and the mean over instructions and the ratio T5 / T3. World models
are perceived once per instruction (adaptive, from the LPM's symbols) and per scene (complete) before timing,
so perception is not part of it.

    .venv/bin/python benchmarks/sg_speed.py                  # scene05, 15 repeats, per-instruction lines
    .venv/bin/python benchmarks/sg_speed.py --scene all -r 5 # the whole corpus (~2 min)
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from pathlib import Path


def _cpu_median(call: Callable[[], object], repeats: int) -> float:
    call()
    call()
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        call()
        times.append(time.process_time() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="scene05", help="a scene id, or 'all'")
    parser.add_argument("-r", "--repeats", type=int, default=15)
    parser.add_argument("--models", type=Path, default=None, help="folder with lpm.joblib and sg.joblib")
    args = parser.parse_args()

    from lpmtool import paths
    from lpmtool.corpus import load_corpus
    from lpmtool.models import LanguagePerceptionModel, SymbolGroundingModel
    from lpmtool.perception.pipeline import Pipeline
    from lpmtool.world import get_observation

    models = args.models or paths.models_dir()
    lpm = LanguagePerceptionModel.load(models / "lpm.joblib")
    sg = SymbolGroundingModel.load(models / "sg.joblib")
    pipeline = Pipeline()
    instructions = [i for i in load_corpus().instructions if args.scene in ("all", i.scene)]
    complete: dict[str, object] = {}
    t1, t3, t5 = [], [], []
    for ins in instructions:
        obs = get_observation(ins.scene)
        if ins.scene not in complete:
            complete[ins.scene] = pipeline.perceive(obs, "complete")
        full = complete[ins.scene]
        adaptive = pipeline.perceive(obs, lpm.predict(ins.phrases))
        n_phrases = len(list(ins.phrases.walk()))
        t1.append(_cpu_median(lambda ins=ins: lpm.predict(ins.phrases), args.repeats))
        t3.append(_cpu_median(lambda ins=ins, wm=adaptive: sg.ground(ins.phrases, wm), args.repeats) / n_phrases)
        t5.append(_cpu_median(lambda ins=ins, wm=full: sg.ground(ins.phrases, wm), args.repeats) / n_phrases)
        if args.scene != "all":
            print(f"{ins.id}  Υ* {len(adaptive.objects):2d} / Υ {len(full.objects):2d} objects  "
                  f"T1 {t1[-1] * 1e3:5.2f} ms  T3 {t3[-1] * 1e3:6.2f}  T5 {t5[-1] * 1e3:6.2f} ms/phrase")
    med = {k: statistics.median(v) * 1e3 for k, v in (("T1", t1), ("T3", t3), ("T5", t5))}
    mean3, mean5 = statistics.mean(t3) * 1e3, statistics.mean(t5) * 1e3
    print(f"[{args.scene}: {len(instructions)} instructions, {args.repeats} repeats, CPU time] "
          f"T1 median {med['T1']:.2f} ms/instruction | T3 median {med['T3']:.2f} ms/phrase | "
          f"T5 median {med['T5']:.2f} ms/phrase | T5/T3 of medians {med['T5'] / med['T3']:.2f} | "
          f"means T3 {mean3:.2f} / T5 {mean5:.2f} -> {mean5 / mean3:.2f}")


if __name__ == "__main__":
    main()
