"""Run experiments 1-3 (and optionally the scaling study) and write `results/`.

Order matters for honest timings: first the parallel work whose result does not depend on timing (experiment 1's
sweeps and the held-out fits), then every timed measurement sequentially in this process (experiment 2), then
the SG fits (parallel again) and the SG timings (sequential), then the scaling study. Nothing of ours runs in
parallel while a clock is running; the machine may still be shared, which the summary records.

`EvalResults` holds the raw per-instruction records; tables and figures are rebuilt from them by
`lpmtool.experiments.tables` / `.figures`, by `lpmtool eval` and by the notebooks alike.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from lpmtool.atomic import atomic_write_bytes
from lpmtool.experiments import bounds as ratio_bounds
from lpmtool.experiments import exp1_lpm_accuracy as exp1
from lpmtool.experiments import exp2_perception as exp2
from lpmtool.experiments import exp3_grounding as exp3
from lpmtool.experiments import exp4_task_success as exp4
from lpmtool.experiments import figures, paper, scaling, tables
from lpmtool.experiments.machine import machine_info
from lpmtool.experiments.parallel import Executor
from lpmtool.experiments.progress import Reporter
from lpmtool.experiments.settings import EvalSettings
from lpmtool.experiments.stats import mean_ci
from lpmtool.experiments.toolkit import Toolkit
from lpmtool.output import json_default

# The targets, checked in the summary.
TARGETS = {"perception_ratio": 5.0, "sg_ratio": 10.0, "lpm_loo_accuracy": 0.90, "sg_accuracy": 0.90,
           "adaptive_growth": 1.8}


@dataclass
class EvalResults:
    """Everything a run measured (raw records) and where/how it ran."""

    settings: EvalSettings
    trials: list[exp1.TrialResult] = field(default_factory=list)
    held_out: list[exp1.LooResult] = field(default_factory=list)
    perception: list[exp2.PerceptionRecord] = field(default_factory=list)
    grounding: list[exp3.GroundingRecord] = field(default_factory=list)
    scaling: list[scaling.ScalingRecord] = field(default_factory=list)
    execution: list[exp4.TaskRecord] = field(default_factory=list)  # Table 4 (`with_execution`)
    execution_frames: bytes | None = None  # PNG strip of the arm at work (not in results.json)
    machine: dict[str, Any] = field(default_factory=machine_info)
    stage_seconds: dict[str, float] = field(default_factory=dict)
    wall_time_s: float = 0.0
    backend: str = "sequential"
    jobs: int = 1
    notes: list[str] = field(default_factory=list)
    bounds: dict[str, Any] = field(default_factory=dict)  # `ratio_bounds.Bounds.to_dict`

    # -- tables and figures (rebuilt from the records) --------------------------------------------------------
    def accuracy_table(self) -> pd.DataFrame:
        return exp1.accuracy_table(self.trials, self.held_out, loo_label=self.settings.held_out_label)

    def table1(self) -> pd.DataFrame:
        return tables.table1(self.perception)

    def table2(self) -> pd.DataFrame:
        return tables.table2(self.grounding)

    def table3(self) -> pd.DataFrame:
        return tables.table3(self.perception, self.grounding)

    def table4(self) -> pd.DataFrame:
        return exp4.table4(self.execution)

    def scaling_table(self) -> pd.DataFrame:
        return scaling.scaling_table(self.scaling)

    def figure4(self) -> Any:
        return figures.figure4(self.accuracy_table(), self.table1(), self.table2())

    def headline(self) -> dict[str, float]:
        """The numbers the issue sets targets for (NaN where a part did not run)."""
        t3 = self.table3().set_index("type")
        loo = [1.0 if r.correct else 0.0 for r in self.held_out]
        out = {"perception_ratio": float(t3.loc["ratio", "T_P_s"]) if self.perception else math.nan,
               "sg_ratio": float(t3.loc["ratio", "T_SG_ms"]) if self.grounding else math.nan,
               "lpm_loo_accuracy": mean_ci(loo).mean,
               "sg_accuracy_adaptive": float(t3.loc["adaptive", "sg_accuracy"]),
               "sg_accuracy_complete": float(t3.loc["complete", "sg_accuracy"])}
        if self.scaling:
            st = self.scaling_table()
            out["adaptive_growth"] = scaling.growth(st, "T1T2_s")
            out["complete_growth"] = scaling.growth(st, "T4_s")
            # what adaptive perception grows with: the objects its configurations keep (Υ*), not the scene
            out["adaptive_objects_growth"] = scaling.growth(st, "adaptive_objects")
        if self.execution:
            out.update(exp4.headline(self.execution))
        return out

    # -- serialisation ----------------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "settings": self.settings.to_dict(), "machine": self.machine, "wall_time_s": self.wall_time_s,
            "stage_seconds": self.stage_seconds, "backend": self.backend, "jobs": self.jobs, "notes": self.notes,
            "headline": self.headline(),
            "exp1": {"trials": [vars(t) for t in self.trials],
                     "held_out": [{"instruction": r.instruction, "predicted": r.predicted, "gold": r.gold,
                                   "correct": r.correct} for r in self.held_out]},
            "exp2": [r.to_dict() for r in self.perception],
            "exp3": [r.to_dict() for r in self.grounding],
            "scaling": [r.to_dict() for r in self.scaling],
            "exp4": [r.to_dict() for r in self.execution],
            "bounds": self.bounds,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EvalResults:
        return cls(
            settings=EvalSettings.from_dict(d["settings"]),
            trials=[exp1.TrialResult(**t) for t in d["exp1"]["trials"]],
            held_out=[exp1.LooResult(r["instruction"], r["predicted"], r["gold"]) for r in d["exp1"]["held_out"]],
            perception=[exp2.PerceptionRecord.from_dict(r) for r in d["exp2"]],
            grounding=[exp3.GroundingRecord.from_dict(r) for r in d["exp3"]],
            scaling=[scaling.ScalingRecord.from_dict(r) for r in d.get("scaling", [])],
            execution=[exp4.TaskRecord.from_dict(r) for r in d.get("exp4", [])],
            machine=d.get("machine", {}), stage_seconds=d.get("stage_seconds", {}),
            wall_time_s=d.get("wall_time_s", 0.0), backend=d.get("backend", "?"), jobs=d.get("jobs", 1),
            notes=d.get("notes", []), bounds=d.get("bounds", {}))

    @classmethod
    def load(cls, path: str | Path) -> EvalResults:
        """Read a `results.json` written by `lpmtool eval`."""
        path = Path(path)
        if path.is_dir():
            path = path / "results.json"
        return cls.from_dict(json.loads(path.read_text()))


class _Stages:
    def __init__(self, into: dict[str, float]) -> None:
        self.into = into

    def __call__(self, name: str) -> Any:
        stages = self

        class _Clock:
            def __enter__(self) -> None:
                self.start = time.perf_counter()

            def __exit__(self, *exc: object) -> None:
                stages.into[name] = round(time.perf_counter() - self.start, 3)

        return _Clock()


def run_eval(toolkit: Toolkit, settings: EvalSettings | None = None, *, jobs: int = 1,
             dask_address: str | None = None, with_scaling: bool = False, with_execution: bool = False,
             reporter: Reporter | None = None) -> EvalResults:
    """Run experiments 1-3 (and the scaling study, and Table 4's task success) on `toolkit`; the raw results."""
    settings = settings or EvalSettings.full()
    reporter = reporter or Reporter()
    start = time.perf_counter()
    with reporter.task("checking the corpus, scenes and models", 1) as advance:
        toolkit.check()  # corpus, scenes, models: one clear line before any long work
        advance(1)
    if settings.noise != "none":  # every observation through the depth-noise model (lpmtool.world.noise)
        from lpmtool.evaluation.noise import NoisyToolkit

        toolkit = NoisyToolkit(toolkit, settings.noise, settings.seed)
    instructions = toolkit.instructions()
    results = EvalResults(settings=settings, jobs=jobs)
    stage = _Stages(results.stage_seconds)
    lpm_factory, sg_factory = toolkit.lpm_factory(), toolkit.sg_factory()

    with Executor(jobs, dask_address) as executor:
        results.backend = executor.backend
        with stage("exp1_sweep"):
            results.trials = exp1.run_fraction_sweep(instructions, lpm_factory, fractions=settings.fractions,
                                                     trials=settings.trials, seed=settings.seed,
                                                     executor=executor, reporter=reporter)
        with stage("exp1_held_out"):
            held_out = exp1.run_leave_one_out(instructions, lpm_factory, seed=settings.seed, folds=settings.folds,
                                              executor=executor, reporter=reporter)
        timed_instructions = _per_scene(instructions, settings.timed_per_scene)
        with stage("exp2_timings"):
            run = exp2.run_perception(timed_instructions, held_out, toolkit, repeats=settings.repeats,
                                      reporter=reporter)
        results.perception = run.records
        results.held_out = [exp1.LooResult(r.instruction, r.predicted, r.gold) for r in held_out]
        del held_out  # the 100 fitted LPMs are no longer needed
        with stage("exp3_fits"):
            examples, models = _fit_scene_models(toolkit, settings, instructions, run, sg_factory, executor,
                                                 reporter, results.notes)
        with stage("exp3_timings"):
            results.grounding = exp3.run_grounding(timed_instructions, models, run.adaptive, run.complete,
                                                   run.ground_truths, toolkit, repeats=settings.repeats,
                                                   reporter=reporter)
        exp2.add_deferred_pose(results.perception, results.grounding)  # T2 includes the demand-driven pose
        if results.perception and results.grounding:
            results.bounds = ratio_bounds.corpus_bounds(results.perception, results.grounding, run.complete,
                                                        results.headline(), run.adaptive.values()).to_dict()
        if with_scaling:
            with stage("scaling"):
                lpm = lpm_factory(settings.seed)
                lpm.fit(instructions)
                sg = sg_factory(settings.seed)
                sg.fit([e for i in instructions for e in examples.get(i.id, [])])
                results.scaling = scaling.run_scaling(
                    toolkit, instructions, lpm, sg, sizes=settings.scaling_sizes,
                    per_world=settings.scaling_instructions, repeats=settings.scaling_repeats,
                    seed=settings.seed, reporter=reporter)
        if with_execution:
            _run_execution(toolkit, timed_instructions, results, stage, reporter)
    results.wall_time_s = round(time.perf_counter() - start, 2)
    return results


def _fit_scene_models(toolkit: Toolkit, settings: EvalSettings, instructions: list[Any], run: Any,
                      sg_factory: Any, executor: Executor, reporter: Reporter, notes: list[str]
                      ) -> tuple[dict, Any]:
    """Experiment 3's SG training: the examples from the complete world models, and the per-scene models."""
    # Under a noise model the SG still learns from the clean world models: the models are trained once,
    # on annotated data, and the sensor changes at test time (trained on noisy world models it learns
    # their errors: Υ 90% against 93% under Kinect, docs/PERCEPTION.md).
    train_kit, train_complete = toolkit, run.complete
    if settings.noise != "none":
        train_kit = toolkit.toolkit
        train_complete = {s: train_kit.perceive(train_kit.observation(s), "complete") for s in run.complete}
        notes.append(f"noise {settings.noise}: the SG models train on clean world models and are "
                     "tested on the noisy ones")
    examples, skipped = exp3.training_examples(instructions, train_kit, train_complete, run.ground_truths,
                                               reporter=reporter)
    if skipped:
        notes.append(f"SG training: {skipped} (instruction, world model) pairs skipped because "
                     "perception did not find every referent")
    models = exp3.train_scene_models(instructions, examples, sg_factory, seed=settings.seed,
                                     folds=settings.sg_folds, executor=executor, reporter=reporter)
    return examples, models


def _run_execution(toolkit: Toolkit, timed_instructions: list[Any], results: EvalResults, stage: _Stages,
                   reporter: Reporter) -> None:
    """Table 4's task success (when the toolkit can carry out instructions), and its frames figure."""
    task_runner = exp4.task_runner_for(toolkit)
    if task_runner is None:
        results.notes.append("Table 4 not run: this toolkit cannot carry out instructions")
        return
    with stage("exp4_execution"):  # sequential, in this process: time per instruction is measured
        results.execution = exp4.run_task_success(timed_instructions, task_runner, reporter=reporter)
        shown = exp4.frames_instruction(results.execution, timed_instructions)
        if shown is not None and hasattr(task_runner, "frames"):
            results.execution_frames = task_runner.frames(shown.scene, shown.text)
            results.notes.append(f"table4_frames.png: {shown.id} ({shown.text!r}), adaptive perception")


def _per_scene(instructions: list[Any], k: int | None) -> list[Any]:
    """The first `k` instructions of every scene (all when k is None), in corpus order."""
    if k is None:
        return list(instructions)
    seen: dict[str, int] = {}
    out = []
    for inst in instructions:
        if seen.get(inst.scene, 0) < k:
            out.append(inst)
            seen[inst.scene] = seen.get(inst.scene, 0) + 1
    return out


# -- writing results/ -------------------------------------------------------------------------------------------
def render_files(results: EvalResults) -> dict[str, bytes]:
    """Every output file's name and content, rendered in memory (so a Ctrl-C never stops a file half-way)."""
    acc, t1, t2, t3 = results.accuracy_table(), results.table1(), results.table2(), results.table3()
    files: dict[str, bytes] = {
        "exp1_accuracy.csv": acc.to_csv(index=False).encode(),
        "exp1_accuracy.md": tables.accuracy_markdown(acc).encode(),
        "table1.csv": t1.to_csv(index=False).encode(), "table1.md": tables.table1_markdown(t1).encode(),
        "table2.csv": t2.to_csv(index=False).encode(), "table2.md": tables.table2_markdown(t2).encode(),
        "table3.csv": t3.to_csv(index=False).encode(), "table3.md": tables.table3_markdown(t3).encode(),
        "figure4.png": figures.png_bytes(results.figure4()),
    }
    if results.scaling:
        st = results.scaling_table()
        files["scaling.csv"] = st.to_csv(index=False).encode()
        files["scaling.png"] = figures.png_bytes(figures.scaling_figure(st))
    if results.execution:
        t4 = results.table4()
        files["table4.csv"] = t4.to_csv(index=False).encode()
        files["table4.md"] = exp4.table4_markdown(t4, results.execution).encode()
    if results.execution_frames:
        files["table4_frames.png"] = results.execution_frames
    files["summary.md"] = summary_markdown(results).encode()
    files["results.json"] = (json.dumps(results.to_dict(), indent=1, default=json_default) + "\n").encode()
    return files


def write_results(results: EvalResults, out_dir: str | Path) -> list[Path]:
    """Write every output file into `out_dir`, each atomically; returns the paths written."""
    out = Path(out_dir)
    files = render_files(results)
    return [atomic_write_bytes(out / name, data) for name, data in files.items()]


def _status(value: float, target: float, higher_is_better: bool = True) -> str:
    if math.isnan(value):
        return "not measured"
    ok = value >= target if higher_is_better else value <= target
    return "meets target" if ok else "below target" if higher_is_better else "above target"


def summary_markdown(results: EvalResults) -> str:
    """The headline ratios and accuracies against the paper and the targets, the machine, the run's cost."""
    h = results.headline()
    s = results.settings
    m = results.machine
    lines = [
        "# lpmtool eval — summary", "",
        f"Protocol: {'--quick' if s.quick else 'full (the paper)'}; training fractions "
        f"{', '.join(f'{k:.1f}' for k in s.fractions)} × {s.trials} trials; held-out predictions: "
        f"{s.held_out_label}; SG trained {s.sg_label}; timed instructions: "
        f"{'all' if s.timed_per_scene is None else f'{s.timed_per_scene} per scene'}; {s.repeats} timed repeat(s) "
        f"per measurement (median); seed {s.seed}.", "",
        "| headline | ours | paper | target | |", "|---|---|---|---|---|",
        f"| perception ratio T4/(T1+T2) | {h['perception_ratio']:.2f} | 4.19 | ≥ {TARGETS['perception_ratio']:g} | "
        f"{_status(h['perception_ratio'], TARGETS['perception_ratio'])} |",
        f"| per-phrase SG ratio T5/T3 | {h['sg_ratio']:.2f} | 9.30 | ≥ {TARGETS['sg_ratio']:g} | "
        f"{_status(h['sg_ratio'], TARGETS['sg_ratio'])} |",
        f"| LPM {s.held_out_label} accuracy | {100 * h['lpm_loo_accuracy']:.1f}% | 84% | "
        f"≥ {100 * TARGETS['lpm_loo_accuracy']:.0f}% | {_status(h['lpm_loo_accuracy'], TARGETS['lpm_loo_accuracy'])} |",
        f"| SG accuracy on Υ* (adaptive) | {100 * h['sg_accuracy_adaptive']:.1f}% | 66% | "
        f"≥ {100 * TARGETS['sg_accuracy']:.0f}% | {_status(h['sg_accuracy_adaptive'], TARGETS['sg_accuracy'])} |",
        f"| SG accuracy on Υ (complete) | {100 * h['sg_accuracy_complete']:.1f}% | 63% | "
        f"≥ {100 * TARGETS['sg_accuracy']:.0f}% | {_status(h['sg_accuracy_complete'], TARGETS['sg_accuracy'])} |",
    ]
    if "adaptive_growth" in h:
        lines += [f"| adaptive T1+T2 growth, {min(s.scaling_sizes)}→{max(s.scaling_sizes)} objects | "
                  f"{h['adaptive_growth']:.2f}× | — | ≤ {TARGETS['adaptive_growth']:g}× | "
                  f"{_status(h['adaptive_growth'], TARGETS['adaptive_growth'], higher_is_better=False)} |",
                  f"| complete T4 growth, {min(s.scaling_sizes)}→{max(s.scaling_sizes)} objects | "
                  f"{h['complete_growth']:.2f}× | — | grows | |"]
        if "adaptive_objects_growth" in h:
            lines += [f"| Υ* size growth, {min(s.scaling_sizes)}→{max(s.scaling_sizes)} objects | "
                      f"{h['adaptive_objects_growth']:.2f}× | — | (the objects adaptive perception keeps) | |"]
    if results.execution:
        gap = h["task_success_complete"] - h["task_success_adaptive"]
        lines += [f"| task success, adaptive (Table 4) | {100 * h['task_success_adaptive']:.0f}% | — | "
                  f"≥ {100 * exp4.TARGET_SUCCESS:.0f}% | {_status(h['task_success_adaptive'], exp4.TARGET_SUCCESS)} |",
                  f"| task success, complete (Table 4) | {100 * h['task_success_complete']:.0f}% | — | adaptive ≤ "
                  f"{100 * exp4.MAX_GAP:.0f} points below | "
                  f"{'meets target' if gap <= exp4.MAX_GAP + 1e-9 else 'adaptive too far below'} |"]
    if results.grounding:
        adaptive_ok = h["sg_accuracy_adaptive"] >= h["sg_accuracy_complete"]
        lines += ["", f"SG accuracy adaptive {'is not below' if adaptive_ok else 'is BELOW'} complete."]
    lines += [
        "", f"Instructions: {len(results.perception)}; scenes: {len({r.scene for r in results.perception})}.",
    ]
    if results.bounds:
        lines += ["", *ratio_bounds.bounds_markdown(ratio_bounds.Bounds.from_dict(results.bounds))]
    lines += [
        "", "## Machine", "",
        f"- CPU: {m.get('cpu', '?')}, {m.get('cores', '?')} cores ({m.get('usable_cores', '?')} usable)",
        f"- Python {m.get('python', '?')} on {m.get('platform', '?')}",
        f"- Date: {m.get('date', '?')}",
        f"- Wall time: {results.wall_time_s:.1f} s ({results.wall_time_s / 60:.1f} min); parallel backend "
        f"{results.backend}, jobs {results.jobs}",
        "- Stages (s): " + ", ".join(f"{k} {v:.1f}" for k, v in results.stage_seconds.items()),
        f"- Paper's machine: {paper.MACHINE}",
    ]
    if results.execution:
        lines += ["", "## Table 4 (beyond the paper): task success", "",
                  exp4.table4_markdown(results.table4()).rstrip()]
    lines += [
        "", "## Method notes", "",
        "- T1: the instruction's held-out LPM's `predict` wall time; T2/T4: the pipeline's own `total_s` "
        "(point cloud + segmentation + elements); T3/T5: the SG model's `per_phrase_s`.",
        "- Timings are medians of repeats, measured sequentially in one process after a warm-up, never while "
        "the parallel sweeps run. The machine may be shared with other work: treat them as indicative.",
        f"- The SG model is trained {s.sg_label} (it never saw the test instruction's scene), on gold "
        "Γ^S annotations mapped to world-model ids, on Υ and on gold-configuration Υ*.",
        "- Table 1/2 'mean' rows of ours are over all instructions (the paper's are as printed).",
    ]
    lines += [f"- {n}" for n in results.notes]
    return "\n".join(lines) + "\n"
