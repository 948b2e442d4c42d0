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
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

#: Scenes of the benchmark corpus (about 14 instructions each, 4-5 of them reference cases).
BENCH_SCENES = 30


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

    def table(self) -> list[dict[str, Any]]:
        """Rows per construction type (then overall): n and accuracy per mode."""
        groups: dict[str, dict[str, list[bool]]] = defaultdict(lambda: defaultdict(list))
        for o in self.outcomes:
            groups[o.type][o.mode].append(o.right)
        rows = []
        for t in sorted(groups, key=lambda t: (t.startswith("seen:"), t.startswith("reference:"), t)):
            g = groups[t]
            rows.append({"type": t, "held_out": t in self.held_out, "n": len(g["adaptive"]),
                         "adaptive": _mean(g["adaptive"]), "complete": _mean(g["complete"])})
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
                "outcomes": [o.__dict__ for o in self.outcomes]}

    def markdown(self) -> str:
        lines = ["| construction type | held out of training | n | adaptive | complete |", "|---|---|---|---|---|"]
        for r in self.table():
            lines.append(f"| {r['type']} | {'yes' if r['held_out'] else 'no'} | {r['n']} | "
                         f"{r['adaptive']:.1%} | {r['complete']:.1%} |")
        n = len([o for o in self.outcomes if o.mode == "adaptive"])
        lines.append(f"| **all** | | {n} | {self.overall('adaptive'):.1%} | {self.overall('complete'):.1%} |")
        return "\n".join(lines)


def _mean(xs: list[bool]) -> float:
    return sum(xs) / len(xs) if xs else float("nan")


def run_generalization(*, bench_scenes: int = BENCH_SCENES, train_scenes: int | None = None,
                       progress: Callable[[str], None] | None = None) -> GeneralizationResults:
    """Train on everything but the held-out types, test on the benchmark corpus in both modes."""
    from lpmtool import paths
    from lpmtool.corpus.generated import HELD_OUT, VERSION, generated_corpus, primary_type
    from lpmtool.grounder import Grounder
    from lpmtool.models.lpm import LanguagePerceptionModel
    from lpmtool.models.sg import SymbolGroundingModel
    from lpmtool.training import (
        GENERATED_SCENES,
        SG_NEGATIVE_BUDGET,
        production_instructions,
        sg_examples,
    )

    say = progress or (lambda m: None)
    res = GeneralizationResults(held_out=HELD_OUT)
    t0 = time.perf_counter()
    scenes = train_scenes or GENERATED_SCENES
    train = production_instructions(generated_scenes=scenes, exclude_types=HELD_OUT, progress=say)
    res.train_instructions = len(train)
    # the benchmark's models are trained once per corpus version and size, then reused (like the label network)
    versions = f"lpm{LanguagePerceptionModel.FEATURES}-sg{SymbolGroundingModel.FEATURES}"
    folder = paths.models_dir() / "generalization" / f"v{VERSION}-n{scenes}-{len(train)}-{versions}"
    if (folder / "lpm.joblib").exists() and (folder / "sg.joblib").exists():
        lpm, sg = LanguagePerceptionModel.load(folder / "lpm.joblib"), SymbolGroundingModel.load(folder / "sg.joblib")
        say(f"generalization: models trained without {', '.join(HELD_OUT)} loaded from {folder}")
    else:
        say(f"generalization: training on {len(train)} instructions without {', '.join(HELD_OUT)}")
        lpm = LanguagePerceptionModel().fit(train)
        sg = SymbolGroundingModel(negative_budget=SG_NEGATIVE_BUDGET).fit(
            sg_examples(train, sg_world="both", progress=say))
        lpm.save(folder / "lpm.joblib")
        sg.save(folder / "sg.joblib")
    res.train_s = time.perf_counter() - t0
    bench = generated_corpus("bench", n_scenes=bench_scenes, progress=say).instructions
    grounder = Grounder.of(lpm, sg)
    t0 = time.perf_counter()
    for k, ins in enumerate(bench):
        kind = primary_type(ins.types, ins.status)
        for complete in (False, True):
            r = grounder.ground(ins.spec, ins.phrases, complete=complete)
            right, why = _score(ins, r, grounder, res)
            res.outcomes.append(Outcome(ins.id, ins.text, kind, r.mode, ins.status, r.status, right, why))
        if (k + 1) % 50 == 0:
            say(f"generalization: {k + 1}/{len(bench)} test instructions")
    res.test_s = time.perf_counter() - t0
    return res


def _true_constraints(result: Any) -> list[str]:
    from lpmtool.symbols import parse_task_symbol

    out = []
    for c in result.constraints:
        sym = parse_task_symbol(c)
        ids = [result.true_id(o) or f"?{o}" for o in sym.objects]
        out.append(f"constraint:pick({ids[0]})" if sym.value == "pick"
                   else f"constraint:place({ids[0]},{sym.args[1]},{ids[1]})")
    return out


def _score(ins: Any, r: Any, grounder: Any, res: GeneralizationResults) -> tuple[bool, str]:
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
            res.alternatives_checked += 1
            try:
                parse_phrases(f"pick up {text}")
                ok = grounder.describe(text, r.world_model) == [cid] and cid in r.candidates
            except BadInput:
                ok = False
            res.alternatives_ok += ok
            if not ok:
                return False, f"alternative {text!r} does not ground to {cid} alone"
    return True, ""
