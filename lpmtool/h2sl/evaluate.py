"""Cross-validation of the h2sl model on h2sl's corpus, with folds by world (a test world is never trained on).

Metrics, per held-out example: *root accuracy*, the root's predicted grounding set equal to the gold one as sets
(h2sl's evaluator compares the root's grounding sets); *complete-tree accuracy*, every node's set equal; the
*per-phrase inference time*, the example's whole inference (its symbol space included) divided by its phrases,
as wall-clock time (the engine's `Inference.total_s`) and as the thread's CPU time (what a loaded machine does
not inflate).
"""

from __future__ import annotations

import statistics
import time
from collections import Counter, defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from lpmtool.errors import BadInput
from lpmtool.h2sl.model import H2slModel
from lpmtool.h2sl.reader import H2slExample


def world_folds(examples: Sequence[H2slExample], k: int, seed: int = 0) -> list[int]:
    """The fold of each example: worlds shuffled under `seed`, then each (largest first) to the fold with the
    fewest examples so far. Every example of a world is in the same fold."""
    worlds = sorted({e.world_key for e in examples})
    if len(worlds) < 2:
        where = f"{examples[0].path.parent}: " if examples else ""
        raise BadInput(f"{where}cross-validation by world needs examples of at least 2 worlds, found {len(worlds)}")
    if not 2 <= k <= len(worlds):
        raise BadInput(f"--folds: {k} folds need 2 to {len(worlds)} (the number of worlds)")
    count = Counter(e.world_key for e in examples)
    order = [worlds[i] for i in np.random.default_rng(seed).permutation(len(worlds))]
    order.sort(key=lambda w: -count[w])  # stable: ties keep the shuffled order
    load = [0] * k
    fold_of = {}
    for w in order:
        f = min(range(k), key=lambda i: (load[i], i))
        fold_of[w] = f
        load[f] += count[w]
    return [fold_of[e.world_key] for e in examples]


def family(symbol: str) -> str:
    return symbol.split(":", 1)[0]


#: the example families of `example_family`, in the order it tries them (the first that applies)
EXAMPLE_FAMILIES = ("constraint", "nested container", "container", "index", "number", "spatial relation",
                    "region/abstract container", "object")


def _block_set(symbol: str) -> frozenset[str] | None:
    """A container's objects, if `symbol` is a container."""
    if not symbol.startswith("container:"):
        return None
    return frozenset(symbol[symbol.index("{") + 1:-1].split(","))


def example_family(example: H2slExample) -> str:
    """The family of an example, from its gold tree: the first of `EXAMPLE_FAMILIES` that applies.

    - *constraint*: its root grounds to a constraint ("pick up ...");
    - *nested container*: its root grounds to a container of blocks that is a strict subset of a container a
      phrase below grounds to ("the two nearest blocks in the column of four blocks");
    - *container*: its root grounds to a container of blocks ("the row of seven blocks");
    - *index*: a phrase grounds to an index above 1: an ordinal picks one block ("the third block from the
      left");
    - *number*: a phrase grounds to a number ("two blocks" inside a longer reference);
    - *spatial relation*: a phrase grounds to a spatial relation other than ``na``: a superlative or a relation
      picks one block ("the farthest block", "the block on the left");
    - *region/abstract container*: a phrase grounds to a region, region container or (region) abstract
      container; *object*: anything else."""
    root = example.root
    every = [s for g in example.gold.values() for s in g]
    hands = {o.id for o in example.world.objects if example.types.get(o.id) == "robot"}
    root_sets = [b for b in map(_block_set, root) if b is not None and not b & hands]
    lower = [b for a, g in example.gold.items() if a != example.tree.address
             for b in map(_block_set, g) if b is not None]
    kinds = {family(s) for s in every}
    if "constraint" in {family(s) for s in root}:
        return "constraint"
    if any(r < b for r in root_sets for b in lower):
        return "nested container"
    if root_sets:
        return "container"
    if any(s.startswith("index:") and s != "index:1" for s in every):
        return "index"
    if "number" in kinds:
        return "number"
    if any(s.startswith("spatial_relation:") and s != "spatial_relation:na" for s in every):
        return "spatial relation"
    if kinds & {"region", "region_container", "abstract_container", "region_abstract_container"}:
        return "region/abstract container"
    return "object"


@dataclass
class Evaluation:
    n: int
    folds: int
    root_correct: int
    complete_correct: int
    per_phrase_s: list[float]  # per example: inference time (wall clock, the engine's) / phrases
    per_phrase_cpu_s: list[float]  # per example: the thread's CPU time over the same inference / phrases
    training_s: list[float]  # per fold
    family_errors: dict[str, int] = field(default_factory=dict)  # symbols wrong (missed or extra) over all nodes
    root_family_errors: dict[str, int] = field(default_factory=dict)  # roots wrong, by the families involved
    #: per example family (`example_family`): [roots right, examples]
    root_by_family: dict[str, list[int]] = field(default_factory=dict)
    #: the wrong roots: file name, instruction, family and the gold root symbols not in the space (not generated)
    wrong_roots: list[dict] = field(default_factory=list)

    def summary(self) -> dict:
        ms = [1000 * s for s in self.per_phrase_s]
        return {
            "root_accuracy": self.root_correct / self.n,
            "complete_accuracy": self.complete_correct / self.n,
            "per_phrase_ms": statistics.median(ms),
            "per_phrase_ms_mean": statistics.fmean(ms),
            "per_phrase_cpu_ms": 1000 * statistics.median(self.per_phrase_cpu_s),
            "n": self.n,
            "folds": self.folds,
            "training_s_per_fold": statistics.fmean(self.training_s),
            "family_errors": dict(sorted(self.family_errors.items(), key=lambda kv: -kv[1])),
            "root_errors_by_family": dict(sorted(self.root_family_errors.items(), key=lambda kv: -kv[1])),
            "root_by_family": {f: self.root_by_family.get(f, [0, 0]) for f in EXAMPLE_FAMILIES},
            "wrong_roots": self.wrong_roots,
        }


def cross_validate(examples: Sequence[H2slExample], *, folds: int = 5, seed: int = 0, beam_width: int = 4,
                   progress: Callable[[str], None] | None = None, **model_params) -> Evaluation:
    fold_of = world_folds(examples, folds, seed)
    root = complete = 0
    per_phrase: list[float] = []
    per_phrase_cpu: list[float] = []
    training: list[float] = []
    errors: dict[str, int] = defaultdict(int)
    root_errors: dict[str, int] = defaultdict(int)
    by_family: dict[str, list[int]] = {f: [0, 0] for f in EXAMPLE_FAMILIES}
    wrong_roots: list[dict] = []
    for f in range(folds):
        train = [e for e, g in zip(examples, fold_of, strict=True) if g != f]
        test = [e for e, g in zip(examples, fold_of, strict=True) if g == f]
        t0 = time.perf_counter()
        model = H2slModel(beam_width=beam_width, random_state=seed, **model_params).fit(train)
        training.append(time.perf_counter() - t0)
        model.ground(test[0])  # warm-up (first-use tables), not timed
        for e in test:
            cpu = time.thread_time()
            inf = model.ground(e)
            per_phrase_cpu.append((time.thread_time() - cpu) / len(e.gold))
            per_phrase.append(inf.total_s / len(e.gold))
            ok_root = set(inf.root) == set(e.root)
            root += ok_root
            kind = example_family(e)
            by_family[kind][0] += ok_root
            by_family[kind][1] += 1
            if not ok_root:
                for fam in sorted({family(s) for s in set(inf.root) ^ set(e.root)}):
                    root_errors[fam] += 1
                names = set(model.dcg_.domain.space((e.world, e.types)).names)
                wrong_roots.append({"file": e.path.name, "instruction": e.instruction, "family": kind,
                                    "not_generated": sorted(set(e.root) - names)})
            wrong = [a for a in e.gold if set(inf.nodes[a]) != set(e.gold[a])]
            complete += not wrong
            for a in wrong:
                for s in set(inf.nodes[a]) ^ set(e.gold[a]):
                    errors[family(s)] += 1
        if progress is not None:
            progress(f"fold {f + 1}/{folds}: trained on {len(train)} in {training[-1]:.1f} s, tested {len(test)}; "
                     f"root so far {root}/{len(per_phrase)}")
    return Evaluation(n=len(per_phrase), folds=folds, root_correct=root, complete_correct=complete,
                      per_phrase_s=per_phrase, per_phrase_cpu_s=per_phrase_cpu, training_s=training, family_errors=dict(errors),
                      root_family_errors=dict(root_errors), root_by_family=by_family, wrong_roots=wrong_roots)
