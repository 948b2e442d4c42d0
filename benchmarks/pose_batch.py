"""What batching `pd:6dof`'s registration saves: `register` one candidate at a time against `register_many`.

    .venv/bin/python benchmarks/pose_batch.py [--repeats 5] [--sizes 100]
    git archive e7c085a lpmtool | tar -x -C /tmp/base   # the loop before batching
    .venv/bin/python benchmarks/pose_batch.py --baseline /tmp/base

The candidates and their model kinds are the ones perception hands `pd:6dof`: complete perception on the
corpus scenes and on generated worlds of `--sizes` objects (the scaling study's worlds), and adaptive
perception of the 100 corpus instructions under the LPM's symbols (a few candidates per call). Both sides
register the same candidates in one process, in alternating rounds (A B B A ...), CPU time
(`time.process_time`), median over rounds, per object. The results are checked to be bit-identical first
(`register_many` promises each candidate the result it gets alone). `--baseline DIR`: the one-at-a-time side
is another commit's `lpmtool/perception/registration.py` (its poses are compared to 1e-7).
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from lpmtool.experiments.toolkit import RealToolkit  # noqa: E402
from lpmtool.perception import pose  # noqa: E402
from lpmtool.perception.pipeline import Pipeline  # noqa: E402
from lpmtool.perception.registration import register, register_many  # noqa: E402
from lpmtool.perception.shape_models import library  # noqa: E402
from lpmtool.world import get_observation, list_scenes  # noqa: E402


def _problems(runs, pipeline: Pipeline) -> list[list[tuple]]:
    """Per `pd:6dof` call of these (observation, configuration) runs, the (points, box, kinds, fallback) it
    registers."""
    calls: list[list[tuple]] = []
    original = pose.Pose6Detector.__call__

    def record(self, boxes, points=None, hints=None):
        if points is not None:
            every = tuple(library())
            calls.append([(p, b, pose.model_kinds(h.get("label"), h.get("geometry")), every)
                          for b, p, h in zip(boxes, points, hints or [{}] * len(boxes), strict=True)])
        return original(self, boxes, points, hints)

    pose.Pose6Detector.__call__ = record
    try:
        for obs, configuration in runs:
            pipeline.perceive(obs, configuration)
    finally:
        pose.Pose6Detector.__call__ = original
    return calls


def _same(a, b, tol: float = 0.0) -> bool:
    return (a.kind == b.kind and abs(a.scale - b.scale) <= tol and abs(a.residual - b.residual) <= tol
            and np.allclose(a.rotation, b.rotation, rtol=0, atol=tol)
            and np.allclose(a.translation, b.translation, rtol=0, atol=tol))


def _baseline(root: str):
    """`register` of another commit's registration module (it imports the rest of lpmtool from this one)."""
    path = Path(root) / "lpmtool" / "perception" / "registration.py"
    spec = importlib.util.spec_from_file_location("baseline_registration", path)
    module = sys.modules[spec.name] = importlib.util.module_from_spec(spec)  # (dataclasses look it up)
    spec.loader.exec_module(module)
    return module.register


def _adaptive(pipeline: Pipeline) -> list:
    """The corpus instructions' adaptive runs under the shipped LPM's symbols."""
    from lpmtool import paths
    from lpmtool.corpus import load_corpus
    from lpmtool.models import LanguagePerceptionModel

    lpm = LanguagePerceptionModel.load(paths.models_dir() / "lpm.npz")
    return [(get_observation(i.scene), lpm.predict(i.phrases)) for i in load_corpus().instructions]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sizes", default="100", help="comma-separated generated world sizes ('' for none)")
    parser.add_argument("--baseline", default=None, help="folder holding another commit's lpmtool package")
    args = parser.parse_args()
    pipeline, toolkit = Pipeline(), RealToolkit()
    single = register if args.baseline is None else _baseline(args.baseline)
    tol = 0.0 if args.baseline is None else 1e-7
    sets = {"corpus scenes, complete": [(get_observation(s), "complete") for s in list_scenes()],
            "corpus instructions, adaptive": _adaptive(pipeline)}
    for n in [int(x) for x in args.sizes.split(",") if x]:
        spec, _ = toolkit.world_with_instructions(n, 5, n)  # the scaling study's world of this size
        sets[f"{n}-object world, complete"] = [(toolkit.observation(spec), "complete")]
    for name, runs in sets.items():
        batches = _problems(runs, pipeline)
        n = sum(len(b) for b in batches)

        def one_at_a_time(batches=batches):
            return [[single(p, b, k, fallback=f) for p, b, k, f in batch] for batch in batches]

        def batched(batches=batches):
            return [register_many(batch) for batch in batches]

        assert all(_same(x, y, tol) for bx, by in zip(one_at_a_time(), batched(), strict=True)
                   for x, y in zip(bx, by, strict=True)), "register_many differs from register"
        times: dict[str, list[float]] = {"one at a time": [], "batched": []}
        sides = list(zip(times, (one_at_a_time, batched), strict=True))
        for r in range(args.repeats):
            for label, call in (sides if r % 2 == 0 else sides[::-1]):
                t0 = time.process_time()
                call()
                times[label].append(time.process_time() - t0)
        a, b = (statistics.median(times[k]) / n * 1e3 for k in times)
        same = "identical results" if args.baseline is None else "results equal to 1e-7"
        print(f"{name}: {n} candidates in {len(batches)} calls, {same}; one at a time {a:.2f} ms/object, "
              f"batched {b:.2f} ms/object ({a / b:.2f}x)")


if __name__ == "__main__":
    main()
