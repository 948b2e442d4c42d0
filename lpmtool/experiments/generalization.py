"""The generalization benchmark: instructions of constructions the models never saw, on scenes they never saw.

Models (LPM and SG) train as the production models do (`lpmtool.training.production_instructions`:
the shipped corpus plus the generated training corpus) but with every instruction of a held-out construction
type removed (`lpmtool.corpus.generated.HELD_OUT`: a region inside a relative clause, a superlative inside a
relative clause, a plural kind with a region, a bare "box", two commands the first of which has a relative
clause). They are tested on the generated ``bench`` corpus, on scenes disjoint from every training scene,
through the whole chain (`lpmtool.grounder.Grounder`: LPM, adaptive or complete perception, SG, reference
semantics), in both modes.

Scoring, per instruction: a grounded gold instruction is right when the status is ``grounded`` and the
constraints, written in true ids (the perception evaluator's matching, for scoring only), equal the gold ones;
an absent referent is right when the status is ``nothing``; an ambiguous one when the status is ``ambiguous``
and every alternative the clarification offers parses and grounds, in the same world model, to exactly its
candidate (re-checked here, not taken from the grounder's own bookkeeping).

A third column, *perfect perception*, grounds the same instructions with the same SG model on a world model
built from the scene's ground truth (every object, its true colour, geometry, label, region, position and
box: `truth_world_model`). It is a diagnostic, for the evaluation only, which no model or detector ever sees:
what the language side gets right when perception makes no mistake, so that a reader can tell the errors of
the words from those of the pixels.
"""

from __future__ import annotations

import hashlib
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

#: Scenes of the benchmark corpus (about 14 instructions each, 4-5 of them reference cases).
BENCH_SCENES = 30
#: The short run `lpmtool eval` makes by default (and `--quick`): 10 benchmark scenes, models trained with 30
#: generated scenes (`lpmtool eval --full-generalization`: all 30, with the production set's 100).
SHORT_BENCH_SCENES = 10
SHORT_TRAIN_SCENES = 30
#: Clutter benchmark piles the benchmark also tests on (`lpmtool.world.clutter_sets.BENCH_SEEDS`, the ``piles``
#: generated corpus): all 30 in the full run, 3 in the short one (about 1 min).
PILE_SCENES = 30
SHORT_PILE_SCENES = 3


@dataclass
class Outcome:
    id: str
    text: str
    type: str
    mode: str
    gold_status: str
    status: str
    right: bool
    why: str = ""


@dataclass
class GeneralizationResults:
    outcomes: list[Outcome] = field(default_factory=list)
    train_instructions: int = 0
    held_out: tuple[str, ...] = ()
    train_s: float = 0.0
    test_s: float = 0.0
    alternatives_checked: int = 0
    alternatives_ok: int = 0
    piles: GeneralizationResults | None = None  # the same models on the clutter benchmark piles

    def table(self) -> list[dict[str, Any]]:
        """Rows per construction type (then overall): n and accuracy per mode."""
        groups: dict[str, dict[str, list[bool]]] = defaultdict(lambda: defaultdict(list))
        for o in self.outcomes:
            groups[o.type][o.mode].append(o.right)
        rows = []
        for t in sorted(groups, key=lambda t: (t.startswith("seen:"), t.startswith("reference:"), t)):
            g = groups[t]
            rows.append({"type": t, "held_out": t in self.held_out, "n": len(g["adaptive"]),
                         "adaptive": _mean(g["adaptive"]), "complete": _mean(g["complete"]),
                         "truth": _mean(g["truth"])})
        return rows

    def overall(self, mode: str, *, grounded_only: bool = False) -> float:
        xs = [o.right for o in self.outcomes if o.mode == mode and (not grounded_only or o.gold_status == "grounded")]
        return _mean(xs)

    def held_out_accuracy(self, mode: str) -> float:
        return _mean([o.right for o in self.outcomes if o.mode == mode and o.type in self.held_out])

    def to_dict(self) -> dict[str, Any]:
        return {"train_instructions": self.train_instructions, "held_out": list(self.held_out),
                "train_s": self.train_s, "test_s": self.test_s, "table": self.table(),
                "alternatives_checked": self.alternatives_checked, "alternatives_ok": self.alternatives_ok,
                "outcomes": [o.__dict__ for o in self.outcomes],
                **({"piles": self.piles.to_dict()} if self.piles is not None else {})}

    def markdown(self) -> str:
        truth = any(o.mode == "truth" for o in self.outcomes)
        head = "| construction type | held out of training | n | adaptive | complete |"
        lines = [head + (" perfect perception |" if truth else ""), "|---|---|---|---|---|" + ("---|" if truth else "")]
        for r in self.table():
            lines.append(f"| {r['type']} | {'yes' if r['held_out'] else 'no'} | {r['n']} | "
                         f"{r['adaptive']:.1%} | {r['complete']:.1%} |" + (f" {r['truth']:.1%} |" if truth else ""))
        n = len([o for o in self.outcomes if o.mode == "adaptive"])
        modes = ("adaptive", "complete", "truth") if truth else ("adaptive", "complete")
        lines.append(f"| **all** | | {n} | " + " | ".join(f"{self.overall(m):.1%}" for m in modes) + " |")
        lines.append("| **held-out types** | yes | "
                     f"{len([o for o in self.outcomes if o.mode == 'adaptive' and o.type in self.held_out])} | "
                     + " | ".join(f"{self.held_out_accuracy(m):.1%}" for m in modes) + " |")
        if self.piles is not None and self.piles.outcomes:
            scenes = len({o.id.rsplit("-", 1)[0] for o in self.piles.outcomes})
            lines += ["", f"On the clutter benchmark piles ({scenes} piles, objects lying, leaning and touching; "
                      "never trained on):", "", self.piles.markdown()]
        return "\n".join(lines)


def _mean(xs: list[bool]) -> float:
    return sum(xs) / len(xs) if xs else float("nan")


def run_generalization(*, bench_scenes: int = BENCH_SCENES, train_scenes: int | None = None,
                       pile_scenes: int = 0, progress: Callable[[str], None] | None = None, reporter: Any = None) -> GeneralizationResults:
    """Train on everything but the held-out types, test on the benchmark corpus in both modes.

    Each phase is a task of `reporter` (`lpmtool.experiments.progress.Reporter`) with its count, so that a
    progress line can name it (the generated corpora, the SG's training world models, the fits, the test)."""
    from lpmtool import paths
    from lpmtool.corpus.generated import HELD_OUT, VERSION, generated_corpus
    from lpmtool.errors import BadInput
    from lpmtool.experiments.progress import Reporter
    from lpmtool.grounder import Grounder
    from lpmtool.models.lpm import LanguagePerceptionModel
    from lpmtool.models.sg import SymbolGroundingModel
    from lpmtool.perception.label import default_model_path
    from lpmtool.training import (
        GENERATED_SCENES,
        LPM_FILE,
        SG_FILE,
        SG_NEGATIVE_BUDGET,
        production_instructions,
        sg_examples,
    )

    say = progress or (lambda m: None)
    reporter = reporter or Reporter()
    res = GeneralizationResults(held_out=HELD_OUT)
    t0 = time.perf_counter()
    scenes = train_scenes or GENERATED_SCENES
    with reporter.task("generalization: generated training scenes", scenes) as advance:
        train = production_instructions(generated_scenes=scenes, exclude_types=HELD_OUT, progress=say,
                                        advance=advance)
    res.train_instructions = len(train)
    # the benchmark's models are trained once per corpus version and size, then reused (like the label network)
    # ... and per label network: the SG trains on world models perceived with it
    label = default_model_path()
    digest = hashlib.sha256(label.read_bytes()).hexdigest()[:8] if label.exists() else "none"
    versions = f"lpm{LanguagePerceptionModel.FEATURES}-sg{SymbolGroundingModel.FEATURES}-label{digest}"
    folder = paths.models_dir() / "generalization" / f"v{VERSION}-n{scenes}-{len(train)}-{versions}"
    lpm = sg = None
    if (folder / LPM_FILE).exists() or (folder / SG_FILE).exists():
        try:
            lpm, sg = LanguagePerceptionModel.load(folder / LPM_FILE), SymbolGroundingModel.load(folder / SG_FILE)
            say(f"generalization: models trained without {', '.join(HELD_OUT)} loaded from {folder}")
        except BadInput as exc:  # a damaged or partial cache entry: rebuilt once, saying why
            print(f"lpmtool: note: rebuilding the generalization models ({exc})", file=sys.stderr)
            lpm = sg = None
    if lpm is None or sg is None:
        say(f"generalization: training on {len(train)} instructions without {', '.join(HELD_OUT)}")
        with reporter.task("generalization: SG training world models", len(train)) as advance:
            examples = sg_examples(train, sg_world="both", progress=say, advance=advance)
        with reporter.task("generalization: fitting the LPM and the SG", 2) as advance:
            lpm = LanguagePerceptionModel().fit(train)
            advance(1)
            sg = SymbolGroundingModel(negative_budget=SG_NEGATIVE_BUDGET).fit(examples)
            advance(1)
        del examples
        lpm.save(folder / LPM_FILE)
        sg.save(folder / SG_FILE)
    res.train_s = time.perf_counter() - t0
    with reporter.task("generalization: generated benchmark scenes", bench_scenes) as advance:
        bench = generated_corpus("bench", n_scenes=bench_scenes, progress=say, advance=advance).instructions
    grounder = Grounder.of(lpm, sg)
    truths: dict[str, Any] = {}
    t0 = time.perf_counter()
    with reporter.task("generalization: test instructions", len(bench)) as advance:
        _test(bench, grounder, truths, res, say, advance)
    if pile_scenes:
        with reporter.task("generalization: clutter piles", pile_scenes) as advance:
            piles = generated_corpus("piles", n_scenes=pile_scenes, progress=say, advance=advance).instructions
        res.piles = GeneralizationResults(train_instructions=res.train_instructions, held_out=HELD_OUT)
        with reporter.task("generalization: test instructions on piles", len(piles)) as advance:
            _test(piles, grounder, truths, res.piles, say, advance)
    res.test_s = time.perf_counter() - t0
    return res


def _test(bench: list[Any], grounder: Any, truths: dict[str, Any], res: GeneralizationResults,
          say: Callable[[str], None], advance: Callable[[int], None]) -> None:
    from lpmtool.corpus.generated import primary_type
    from lpmtool.evaluation.matching import TrueIds

    true_ids = TrueIds()  # each benchmark scene's ground truth read once, for the true ids scored
    for k, ins in enumerate(bench):
        kind = primary_type(ins.types, ins.status, ins.template)
        for complete in (False, True):
            r = grounder.ground(ins.spec, ins.phrases, complete=complete, true_ids=true_ids)
            right, why = _score(ins, r, grounder, res)
            res.outcomes.append(Outcome(ins.id, ins.text, kind, r.mode, ins.status, r.status, right, why))
        key = str(ins.spec)
        if key not in truths:
            truths[key] = truth_world_model(ins.spec)
        # the truth world model's ids are the true ids
        r = grounder.ground_world(ins.phrases, truths[key], complete=True,
                                  true_ids=lambda wm, _truth: {o.id: o.id for o in wm.objects})
        right, why = _score(ins, r, grounder, res, count_alternatives=False)
        res.outcomes.append(Outcome(ins.id, ins.text, kind, "truth", ins.status, r.status, right, why))
        if (k + 1) % 50 == 0:
            say(f"generalization: {k + 1}/{len(bench)} test instructions")
        advance(1)


def truth_world_model(scene: Any) -> Any:
    """The world model perfect perception would give (evaluation only): every true object of `scene` with its
    true colour, geometry, label (in the full space), region, position, oriented and axis-aligned boxes; ids
    are the true ids."""
    import numpy as np

    from lpmtool.corpus.resolve import views_of
    from lpmtool.rotations import quaternion_matrix
    from lpmtool.world import get_ground_truth
    from lpmtool.world_model import PerceivedObject, WorldModel

    truth = get_ground_truth(scene)
    objects = []
    for o, v in zip(truth.objects, views_of(truth.objects), strict=True):
        rotation = quaternion_matrix(o.orientation)
        props: dict[str, Any] = {"color": v.color, "geometry": v.geometry, "label": v.label, "region": v.region,
                                 "position": np.asarray(v.position, dtype=float),
                                 # the object's own box: its volume is what "biggest" compares (`TrueObject.volume`)
                                 "obb": (np.asarray(o.position, dtype=float), np.asarray(o.extent, dtype=float),
                                         rotation)}
        if v.aabb is not None:
            props["aabb"] = tuple(np.asarray(b, dtype=float) for b in v.aabb)
        objects.append(PerceivedObject(id=v.id, properties=props))
    return WorldModel(scene_id=str(getattr(truth, "scene_id", "")), objects=objects, configuration=["truth"])


def _true_constraints(result: Any) -> list[str]:
    from lpmtool.symbols import parse_task_symbol

    return [parse_task_symbol(c).renamed(lambda o: result.true_id(o) or f"?{o}").name for c in result.constraints]


def _score(ins: Any, r: Any, grounder: Any, res: GeneralizationResults, *, count_alternatives: bool = True
           ) -> tuple[bool, str]:
    from lpmtool.errors import BadInput
    from lpmtool.language import parse_phrases

    if ins.status == "grounded":
        got = _true_constraints(r)
        if r.status != "grounded":
            return False, f"{r.status}: {r.message}"
        return (sorted(got) == sorted(ins.constraints)), f"{got} vs {ins.constraints}"
    if r.status != ins.status:
        return False, f"{r.status} ({r.constraints or r.message})"
    if ins.status == "ambiguous":
        for cid, text in r.alternatives.items():
            res.alternatives_checked += count_alternatives
            try:
                parse_phrases(f"pick up {text}")
                ok = grounder.describe(text, r.world_model) == [cid] and cid in r.candidates
            except BadInput:
                ok = False
            res.alternatives_ok += ok and count_alternatives
            if not ok:
                return False, f"alternative {text!r} does not ground to {cid} alone"
    return True, ""
