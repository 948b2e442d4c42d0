"""Table 4 (beyond the paper): task success of the simulated arm on the corpus instructions, adaptive vs complete.

Each instruction is grounded as ``lpmtool ground`` does (`lpmtool.grounder.Grounder`, the production models),
carried out by the simulated Panda (`lpmtool.execute`: planning from the world model only) and judged by the
simulator's ground truth afterwards. It succeeds when its constraints, written in true ids through the
perception matching, equal the gold root constraints AND every check passes. A failure is named by kind:

- ``perception``: a gold referent or landmark has no candidate in the world model (not segmented, or left out
  of Υ*), or a constraint's object matches no true object;
- ``grounding``: status ambiguous/nothing, no constraint, or constraints other than the gold ones;
- ``grasp``: the pick failed (no seal, nothing lifted, the wrong or another object lifted, a referent the
  planner refuses);
- ``place``: the referent did not end near/on/in the landmark, or another object moved more than 3 cm.

Time per instruction: the wall clock of the whole ``execute`` call (grounding + planning + simulation), measured
sequentially in the main process after an untimed warm-up, like every timing of ``lpmtool eval``. The models
are the production ones, trained on these very instructions (Table 3 measures grounding held out); Table 4
therefore asks whether a world model the chain grounds is good enough for a robot to act on.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import pandas as pd

from lpmtool.experiments.progress import Reporter
from lpmtool.experiments.stats import mean_ci
from lpmtool.experiments.timing import timed

KINDS = ("perception", "grounding", "grasp", "place")
MODES = ("adaptive", "complete")
TARGET_SUCCESS = 0.90  # the target for adaptive perception
MAX_GAP = 0.02  # adaptive no more than 2 points below complete

#: ``runner(scene, text, complete) -> dict``: `lpmtool.execute.run.execute`'s output (status, constraints,
#: true_ids, checks, timings).
TaskRunner = Callable[[str, str, bool], dict[str, Any]]


@dataclass
class TaskRecord:
    """One instruction carried out in one mode."""

    instruction: str
    scene: str
    mode: str
    success: bool
    kind: str | None  # perception | grounding | grasp | place (None: success)
    reason: str
    seconds: float
    grounding_s: float
    planning_s: float
    simulation_s: float
    gold: list[str] = field(default_factory=list)
    constraints: list[str] = field(default_factory=list)  # in true ids ('?' = matches no true object)

    @property
    def grounded_as_gold(self) -> bool:
        return sorted(self.constraints) == sorted(self.gold)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TaskRecord:
        return cls(**{k: v for k, v in d.items() if k in cls.__dataclass_fields__})


def to_true(constraint: str, true_ids: dict[str, str | None]) -> str:
    """A constraint with world-model ids replaced by the matched true ids (no match -> '?')."""
    from lpmtool.symbols import parse_task_symbol

    return parse_task_symbol(constraint).renamed(lambda oid: true_ids.get(oid) or "?").name


def objects_of(constraints: Sequence[str]) -> set[str]:
    """The object ids the constraints name."""
    from lpmtool.symbols import parse_task_symbol

    return {o for c in constraints for o in parse_task_symbol(c).objects}


def gold_constraints(instruction: Any) -> list[str]:
    """The gold root planning constraints of an instruction."""
    return [s for s in instruction.task.get("/", []) if s.startswith("constraint:")]


def classify(out: dict[str, Any], gold: Sequence[str]) -> tuple[bool, str | None, str]:
    """(success, failure kind or None, reason) of one ``execute`` output against the gold root constraints."""
    true_ids = out.get("true_ids", {})
    mapped = [to_true(c, true_ids) for c in out["constraints"]]
    if sorted(mapped) != sorted(gold):
        perceived = {v for v in true_ids.values() if v}
        missing = objects_of(gold) - perceived
        if missing:
            return False, "perception", f"gold objects {sorted(missing)} not in the world model"
        if out["status"] != "grounded" or not out["constraints"]:
            return False, "grounding", f"status {out['status']}: {out['checks'][0]['reason']}"
        return False, "grounding", f"constraints {mapped} != gold {list(gold)}"
    failed = [c for c in out["checks"] if not c["ok"]]
    if failed:
        return False, failed[0].get("kind", "place"), f"{failed[0]['check']}: {failed[0]['reason']}"
    return True, None, ""


class GrounderRunner:
    """`lpmtool execute` on the production models (loaded on first use, once per process)."""

    def __init__(self, models: Any = None) -> None:
        self.models = models
        self._grounder: Any = None
        self._true_ids: Any = None

    @property
    def grounder(self) -> Any:
        if self._grounder is None:
            from lpmtool.grounder import Grounder

            self._grounder = Grounder(self.models, grammar="paper")  # the paper-protocol tables read the paper's grammar
        return self._grounder

    def __call__(self, scene: str, text: str, complete: bool) -> dict[str, Any]:
        from lpmtool.evaluation.matching import TrueIds
        from lpmtool.execute.run import execute

        if self._true_ids is None:
            self._true_ids = TrueIds()  # each scene's ground truth read once
        return execute(self.grounder, scene, text, complete=complete, true_ids=self._true_ids)

    def frames(self, scene: str, text: str, *, count: int = 5) -> bytes | None:
        """A strip of `count` frames of the arm carrying out `text` in `scene` (adaptive perception), as PNG
        bytes; None when the instruction does not reach the arm."""
        import io

        import numpy as np
        from PIL import Image

        from lpmtool.execute.arm import Arm
        from lpmtool.execute.plan import PlanError, plan
        from lpmtool.world import load_spec

        result = self.grounder.ground(scene, text)
        if result.status != "grounded" or not result.constraints:
            return None
        try:
            steps = plan(result.world_model, result.constraints)
        except PlanError:
            return None
        spec = load_spec(scene)
        with Arm(spec) as arm:  # the run is deterministic: count its steps, then render only `count` of them
            total = arm.run(steps).steps
        at = {int(round(v)) for v in np.linspace(1, total, count)}
        with Arm(spec, frame_steps=at) as arm:
            frames = arm.run(steps).frames
        if not frames:
            return None
        buf = io.BytesIO()
        Image.fromarray(np.concatenate(frames, axis=1)).save(buf, format="PNG", optimize=True)
        return buf.getvalue()


def task_runner_for(toolkit: Any) -> TaskRunner | None:
    """How to carry out an instruction with `toolkit`: its own ``task_runner()`` if it has one, the production
    grounder for the real toolkit in the full space (the production models' space), else None (no Table 4)."""
    own = getattr(toolkit, "task_runner", None)
    if callable(own):
        return own()
    from lpmtool.experiments.toolkit import RealToolkit

    if isinstance(toolkit, RealToolkit) and toolkit.space == "full":
        return GrounderRunner()
    return None


def frames_instruction(records: Sequence[TaskRecord], instructions: Sequence[Any]) -> Any | None:
    """The instruction the frames show: the first one carried out with adaptive perception that places an
    object (else the first success)."""
    done = [r.instruction for r in records if r.mode == "adaptive" and r.success]
    by_id = {i.id: i for i in instructions}
    placing = [i for i in done if any(c.startswith("constraint:place") for c in gold_constraints(by_id[i]))]
    chosen = (placing or done or [None])[0]
    return by_id.get(chosen) if chosen else None


def run_task_success(instructions: Sequence[Any], runner: TaskRunner, *, modes: Sequence[str] = MODES,
                     reporter: Reporter | None = None) -> list[TaskRecord]:
    """Carry out every instruction in every mode, sequentially, after one untimed warm-up."""
    reporter = reporter or Reporter()
    records: list[TaskRecord] = []
    if not instructions:
        return records
    first = instructions[0]
    for mode in modes:  # imports, the first render, model and tree loading: not in the first measurement
        runner(first.scene, first.text, mode == "complete")
    for mode in modes:
        with reporter.task(f"Table 4: execute ({mode})", len(instructions)) as advance:
            for ins in instructions:
                out, wall = timed(runner, ins.scene, ins.text, mode == "complete")
                gold = gold_constraints(ins)
                ok, kind, why = classify(out, gold)
                t = out.get("timings", {})
                records.append(TaskRecord(
                    instruction=ins.id, scene=ins.scene, mode=mode, success=ok, kind=kind, reason=why,
                    seconds=wall, grounding_s=float(t.get("grounding_s", math.nan)),
                    planning_s=float(t.get("planning_s", math.nan)),
                    simulation_s=float(t.get("simulation_s", math.nan)), gold=gold,
                    constraints=[to_true(c, out.get("true_ids", {})) for c in out["constraints"]]))
                advance(1)
    return records


def table4(records: Sequence[TaskRecord]) -> pd.DataFrame:
    """One row per mode: success rate (± 95% CI), seconds per instruction (± CI) and its parts, failures by
    kind, and the success among instructions grounded to the gold constraints (what the arm alone achieves)."""
    rows = []
    for mode in [m for m in MODES if any(r.mode == m for r in records)]:
        rs = [r for r in records if r.mode == mode]
        rate, secs = mean_ci([float(r.success) for r in rs]), mean_ci([r.seconds for r in rs])
        gold = [r for r in rs if r.grounded_as_gold]
        row: dict[str, Any] = {
            "mode": mode, "instructions": len(rs), "success_rate": rate.mean, "success_rate_ci": rate.half_width,
            "seconds": secs.mean, "seconds_ci": secs.half_width,
            "grounding_s": mean_ci([r.grounding_s for r in rs]).mean,
            "planning_s": mean_ci([r.planning_s for r in rs]).mean,
            "simulation_s": mean_ci([r.simulation_s for r in rs]).mean}
        for kind in KINDS:
            row[f"failures_{kind}"] = sum(1 for r in rs if r.kind == kind)
        row["grounded_as_gold"] = len(gold)
        row["success_when_grounded"] = (sum(r.success for r in gold) / len(gold)) if gold else math.nan
        rows.append(row)
    return pd.DataFrame(rows)


def headline(records: Sequence[TaskRecord]) -> dict[str, float]:
    t = table4(records).set_index("mode") if records else None
    out = {}
    for mode in MODES:
        out[f"task_success_{mode}"] = float(t.loc[mode, "success_rate"]) if t is not None and mode in t.index \
            else math.nan
    return out


def table4_markdown(df: pd.DataFrame, records: Sequence[TaskRecord] = ()) -> str:
    """Table 4 in Markdown, then every failure with its kind and reason."""
    rows = []
    for r in df.to_dict("records"):
        rows.append({
            "Perception": r["mode"], "n": str(r["instructions"]),
            "task success": f"{100 * r['success_rate']:.0f}% ± {100 * _nan0(r['success_rate_ci']):.0f}",
            "s / instruction": f"{r['seconds']:.2f} ± {_nan0(r['seconds_ci']):.2f}",
            "grounding / planning / simulation (s)": f"{r['grounding_s']:.2f} / {r['planning_s']:.3f} / "
                                                     f"{r['simulation_s']:.2f}",
            **{f"fail: {k}": str(r[f"failures_{k}"]) for k in KINDS},
            "carried out when grounded as gold": (f"{r['success_when_grounded']:.0%} of {r['grounded_as_gold']}"
                                                  if r["grounded_as_gold"] else "—"),
        })
    text = ("Table 4 (beyond the paper): task success of the simulated Panda on the corpus instructions, "
            "mean ± 95% CI; an instruction succeeds when its constraints equal the gold ones and every "
            "ground-truth check passes. Production models (trained on these instructions).\n\n"
            + pd.DataFrame(rows).to_markdown(index=False, disable_numparse=True) + "\n")
    failures = [r for r in records if not r.success]
    if failures:
        text += "\nFailures:\n\n" + "\n".join(f"- {r.mode} {r.instruction}: **{r.kind}**: {r.reason}"
                                              for r in failures) + "\n"
    return text


def _nan0(x: float) -> float:
    return 0.0 if isinstance(x, float) and math.isnan(x) else x
