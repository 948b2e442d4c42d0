"""Inference speed of the DCG models: T1 (LPM per instruction) and T3 / T5 (SG per phrase on Υ* / Υ).

CPU time (`time.process_time`), not wall clock: the machine is shared, and CPU time of one single-threaded call
is what the engine costs. Each figure is the median over `--repeats` calls after two warm-up calls, per
instruction; the summary gives the median and the mean over instructions and the ratio T5 / T3. World models
are perceived once per instruction (adaptive, from the LPM's symbols) and per scene (complete) before timing,
so perception is not part of it.

Before/after, side by side in one process: `--baseline DIR` names a copy of another commit's package
(``git archive <commit> lpmtool | tar -x -C DIR``). Both sides load the same model files and ground the same
world models, in alternating rounds (`--rounds`), and the outputs are compared (nodes equal, scores to 1e-12).

    .venv/bin/python benchmarks/sg_speed.py                  # scene05, 15 repeats, per-instruction lines
    .venv/bin/python benchmarks/sg_speed.py --scene all -r 5 # the whole corpus (~2 min)
    .venv/bin/python benchmarks/sg_speed.py --scene all -r 5 --baseline /tmp/base
    .venv/bin/python benchmarks/sg_speed.py --baseline /tmp/base --current /tmp/head  # two snapshots
    .venv/bin/python benchmarks/sg_speed.py --cold --baseline /tmp/base  # first grounding per world model
    .venv/bin/python benchmarks/sg_speed.py --scene all -r 6 --baseline /tmp/base --interleave

`--interleave`: both packages' models loaded at once and every timed call alternating between the sides
(A B B A ...), instruction by instruction, rather than a whole pass per side: on a shared machine whose load
changes within a pass, the passes of the two sides see different loads (two copies of one package measured by
rounds differed by 5-12%; interleaved, by 1-2%).

Without `--cold` the repeats ground the same world model objects, so the SG's tables kept per world model (its
symbol space, `lpmtool.models.sg.world_model_space`) are built in the warm-up and not timed; whatever depends on
the words is computed again at every inference.
"""

from __future__ import annotations

import argparse
import copy
import importlib
import statistics
import sys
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


def _load_package(root: str | None):
    """Import `lpmtool` from `root` (None: the installed one), dropping any copy imported before."""
    for name in [m for m in sys.modules if m == "lpmtool" or m.startswith("lpmtool.")]:
        del sys.modules[name]
    while sys.path and sys.path[0].startswith("baseline:"):
        sys.path.pop(0)
    if root is not None:
        sys.path.insert(0, root)
    importlib.invalidate_caches()
    lpmtool = importlib.import_module("lpmtool")
    if root is not None:
        sys.path.pop(0)
    return lpmtool


def _models(models: Path):
    from lpmtool.models import LanguagePerceptionModel, SymbolGroundingModel

    return LanguagePerceptionModel.load(models / "lpm.npz"), SymbolGroundingModel.load(models / "sg.npz")


def _cpu_median_fresh(call: Callable[[object], object], wm, repeats: int) -> float:
    """`_cpu_median` of `call(copy)` where each call gets a new deep copy of `wm` (made outside the timing):
    the first inference on a world model, with nothing kept from earlier ones."""
    call(copy.deepcopy(wm))
    times = []
    for _ in range(repeats):
        fresh = copy.deepcopy(wm)
        t0 = time.process_time()
        call(fresh)
        times.append(time.process_time() - t0)
    return statistics.median(times)


def _measure(lpm, sg, cases, repeats: int, verbose: bool, cold: bool = False) -> dict[str, list]:
    t1, t3, t5, outs = [], [], [], []
    for ins, adaptive, full in cases:
        n_phrases = len(list(ins.phrases.walk()))
        t1.append(_cpu_median(lambda ins=ins: lpm.predict(ins.phrases), repeats))
        if cold:
            t3.append(_cpu_median_fresh(lambda wm, ins=ins: sg.ground(ins.phrases, wm), adaptive, repeats) / n_phrases)
            t5.append(_cpu_median_fresh(lambda wm, ins=ins: sg.ground(ins.phrases, wm), full, repeats) / n_phrases)
        else:
            t3.append(_cpu_median(lambda ins=ins, wm=adaptive: sg.ground(ins.phrases, wm), repeats) / n_phrases)
            t5.append(_cpu_median(lambda ins=ins, wm=full: sg.ground(ins.phrases, wm), repeats) / n_phrases)
        outs.append([(i.nodes, i.score) for i in (lpm.infer(ins.phrases), sg.dcg_.infer(ins.phrases, adaptive),
                                                  sg.dcg_.infer(ins.phrases, full))])
        if verbose:
            print(f"{ins.id}  Υ* {len(adaptive.objects):2d} / Υ {len(full.objects):2d} objects  "
                  f"T1 {t1[-1] * 1e3:5.2f} ms  T3 {t3[-1] * 1e3:6.2f}  T5 {t5[-1] * 1e3:6.2f} ms/phrase")
    return {"T1": t1, "T3": t3, "T5": t5, "outputs": outs}


def _measure_interleaved(sides: dict[str, tuple], cases, repeats: int, cold: bool) -> dict[str, dict[str, list]]:
    """`_measure` of every side at once: per instruction and figure, two warm-up calls a side, then `repeats`
    timed calls a side in A B B A order (each side's median), so both sides see the same load."""
    import copy as _copy

    out = {k: {"T1": [], "T3": [], "T5": [], "outputs": []} for k in sides}
    for ins, adaptive, full in cases:
        n_phrases = len(list(ins.phrases.walk()))
        calls = {}
        for k, (lpm, sg) in sides.items():
            calls[k] = {"T1": (lambda wm=None, lpm=lpm, ins=ins: lpm.predict(ins.phrases), None, 1),
                        "T3": (lambda wm, sg=sg, ins=ins: sg.ground(ins.phrases, wm), adaptive, n_phrases),
                        "T5": (lambda wm, sg=sg, ins=ins: sg.ground(ins.phrases, wm), full, n_phrases)}
        for figure in ("T1", "T3", "T5"):
            for k in sides:
                f, wm, _ = calls[k][figure]
                f(wm)
                f(_copy.deepcopy(wm) if cold and wm is not None else wm)
            times: dict[str, list[float]] = {k: [] for k in sides}
            for r in range(repeats):
                for k in (list(sides) if r % 2 == 0 else list(reversed(sides))):
                    f, wm, _ = calls[k][figure]
                    arg = _copy.deepcopy(wm) if cold and wm is not None else wm
                    t0 = time.process_time()
                    f(arg)
                    times[k].append(time.process_time() - t0)
            for k in sides:
                out[k][figure].append(statistics.median(times[k]) / calls[k][figure][2])
        for k, (lpm, sg) in sides.items():
            out[k]["outputs"].append([(i.nodes, i.score) for i in (lpm.infer(ins.phrases),
                                                                    sg.dcg_.infer(ins.phrases, adaptive),
                                                                    sg.dcg_.infer(ins.phrases, full))])
    return out


def _line(label: str, r: dict[str, list]) -> str:
    med = {k: statistics.median(r[k]) * 1e3 for k in ("T1", "T3", "T5")}
    mean3, mean5 = statistics.mean(r["T3"]) * 1e3, statistics.mean(r["T5"]) * 1e3
    return (f"{label}T1 median {med['T1']:.2f} ms/instruction | T3 median {med['T3']:.3f} ms/phrase | "
            f"T5 median {med['T5']:.3f} ms/phrase | T5/T3 of medians {med['T5'] / med['T3']:.2f} | "
            f"means T3 {mean3:.3f} / T5 {mean5:.3f} -> {mean5 / mean3:.2f}")


def _same(a: list, b: list) -> tuple[bool, float]:
    worst, nodes_equal = 0.0, True
    for xa, xb in zip(a, b, strict=True):
        for (na, sa), (nb, sb) in zip(xa, xb, strict=True):
            nodes_equal &= na == nb
            worst = max(worst, abs(sa - sb) / max(abs(sa), 1e-300))
    return nodes_equal, worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="scene05", help="a scene id, or 'all'")
    parser.add_argument("-r", "--repeats", type=int, default=15)
    parser.add_argument("--models", type=Path, default=None, help="folder with lpm.npz and sg.npz")
    parser.add_argument("--baseline", default=None, help="folder holding another commit's lpmtool package")
    parser.add_argument("--rounds", type=int, default=2, help="alternating rounds with --baseline")
    parser.add_argument("--current", default=None,
                        help="folder holding the package to measure as 'current' (default: the installed one), "
                             "e.g. a snapshot of committed files while the shared tree holds others' edits")
    parser.add_argument("--interleave", action="store_true",
                        help="with --baseline: alternate the two sides call by call (A B B A), not pass by pass")
    parser.add_argument("--cold", action="store_true",
                        help="time each SG grounding on a fresh deep copy of its world model (what is kept per "
                             "world model, the symbol space and its tables, is then built inside the timing)")
    args = parser.parse_args()
    if args.current is not None:
        _load_package(str(Path(args.current).resolve()))

    from lpmtool import paths
    from lpmtool.corpus import load_corpus
    from lpmtool.perception.pipeline import Pipeline
    from lpmtool.world import get_observation

    models = args.models or paths.models_dir()
    lpm, sg = _models(models)
    pipeline = Pipeline()
    instructions = [i for i in load_corpus().instructions if args.scene in ("all", i.scene)]
    complete: dict[str, object] = {}
    cases = []
    for ins in instructions:
        obs = get_observation(ins.scene)
        if ins.scene not in complete:
            complete[ins.scene] = pipeline.perceive(obs, "complete")
        cases.append((ins, pipeline.perceive(obs, lpm.predict(ins.phrases)), complete[ins.scene]))
    if args.baseline is None:
        r = _measure(lpm, sg, cases, args.repeats, args.scene != "all", args.cold)
        print(_line(f"[{args.scene}: {len(instructions)} instructions, {args.repeats} repeats, CPU time] ", r))
        return
    # side by side: each round measures the baseline package, then this one (same files, same world models)
    runs: dict[str, list[dict[str, list]]] = {"baseline": [], "current": []}
    current = str(Path(args.current).resolve()) if args.current is not None else None
    if args.interleave:
        sides = {}
        for side, root in (("baseline", str(Path(args.baseline).resolve())), ("current", current)):
            _load_package(root)
            sides[side] = _models(models)
        for side, r in _measure_interleaved(sides, cases, args.repeats, args.cold).items():
            runs[side].append(r)
    for _ in range(0 if args.interleave else args.rounds):
        current = str(Path(args.current).resolve()) if args.current is not None else None
        for side, root in (("baseline", str(Path(args.baseline).resolve())), ("current", current)):
            _load_package(root)
            runs[side].append(_measure(*_models(models), cases, args.repeats, False, args.cold))
    how = "interleaved call by call (A B B A)" if args.interleave else f"{args.rounds} alternating rounds"
    print(f"[{args.scene}: {len(instructions)} instructions, {args.repeats} repeats, {how}, "
          f"CPU time{', cold: a fresh copy of the world model per grounding' if args.cold else ''}; "
          "per instruction the median over rounds]")
    merged = {}
    for side, rs in runs.items():
        merged[side] = {k: [statistics.median(v) for v in zip(*(r[k] for r in rs), strict=True)]
                        for k in ("T1", "T3", "T5")}
        print(_line(f"{side:9s} ", merged[side]))
    for k in ("T1", "T3", "T5"):
        print(f"speed-up {k} (median of per-instruction ratios): "
              f"{statistics.median(b / c for b, c in zip(merged['baseline'][k], merged['current'][k], strict=True)):.2f}×")
    nodes_equal, worst = _same(runs["baseline"][0]["outputs"], runs["current"][0]["outputs"])
    print(f"outputs: nodes {'identical' if nodes_equal else 'DIFFER'}; largest relative score difference {worst:.1e}")


if __name__ == "__main__":
    main()
