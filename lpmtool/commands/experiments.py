"""`lpmtool eval`: experiments 1-3 of the paper (Tables 1-3, Figure 4) and an optional scaling study."""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import typer

from lpmtool.commands._output import JSON_HELP, emit_json


def register(app: typer.Typer) -> None:
    @app.command("eval")
    def eval_command(
        quick: bool = typer.Option(False, "--quick", help="2 trials per fraction, 5-fold held-out predictions, "
                                   "1 timed repeat: every experiment in under 3 minutes (for CI)."),
        jobs: int = typer.Option(-1, "--jobs", "-j", help="Parallel workers for the accuracy sweeps and fits "
                                 "(-1 = every core). Timings always run sequentially in one process."),
        out: Path = typer.Option(Path("results"), "--out", "-o", help="Folder for tables, figures, summary: new, empty or a previous run's (replaced as a whole at the "
                          "end; an interrupted run leaves it as it was)."),
        with_scaling: bool = typer.Option(False, "--scaling", help="Also run complete vs adaptive perception and "
                                          "SG on generated worlds of 5 to 400 objects (scaling.csv, scaling.png)."),
        dask: str = typer.Option(None, "--dask", metavar="SCHEDULER_ADDRESS", help="Run the sweeps on a Dask "
                                 "cluster (joblib's dask backend), e.g. tcp://10.0.0.5:8786."),
        seed: int = typer.Option(0, "--seed", help="Every random draw derives from it."),
        space: str = typer.Option("full", "--space", help="Perceptual space: full (160 symbols, nouns name their "
                                  "kinds; the default), paper (the paper's 124) or both (full in OUT, paper in "
                                  "OUT/paper124)."),
        noise: str = typer.Option("none", "--noise", help="Depth-noise model of every observation: none, kinect "
                                  "or realsense (docs/WORLD.md); the first space also runs on the clean renders "
                                  "(OUT/clean/) and summary.md puts the two side by side."),
        generalization: bool = typer.Option(True, "--generalization/--no-generalization",
                                            help="Also run the generalization benchmark (constructions held out "
                                            "of training, scenes never trained on; generalization.md): by "
                                            "default a short run, 10 benchmark scenes, models trained with 30 "
                                            "generated scenes."),
        full_generalization: bool = typer.Option(False, "--full-generalization",
                                                 help="The whole generalization benchmark: 30 benchmark scenes, "
                                                 "models trained with the production set's 100 generated scenes."),
        dialogue: bool = typer.Option(True, "--dialogue/--no-dialogue",
                                      help="Also run the simulated-user dialogue benchmark on the production "
                                      "models (dialogue.md): ambiguous instructions answered by a simulated user, "
                                      "questions asked on unambiguous ones; 40 + 40 (200 + 200 with "
                                      "--full-generalization)."),
        execution: bool = typer.Option(True, "--execution/--no-execution",
                                       help="Also carry out the timed instructions with the simulated arm, "
                                       "adaptive and complete (Table 4: table4.md, table4_frames.png)."),
        clutter_piles: int = typer.Option(3, "--clutter-piles", min=0, max=30,
                                          help="Also score complete perception on the first N clutter benchmark "
                                          "piles (clutter.md: found/merged/split, accuracies, pose, BOP AR, "
                                          "time) and Tables 1-4 on their generated instructions (pile_tables.md; "
                                          "Table 4 unless --no-execution); 0: none."),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Run the paper's three experiments on the shipped corpus and write results/ beside the paper's numbers.

        Writes table1-3 (.csv, .md), exp1_accuracy.csv, figure4.png, summary.md and results.json into a staging
        folder beside OUT, swapped in as OUT at the end: an interrupted run (Ctrl-C, SIGTERM: its workers are
        stopped, exit 130 / 143) leaves the previous run's files intact and unmixed. The default is the paper's protocol
        (15 trials per training fraction 0.2-0.9, leave-one-out, 3 timed repeats) in the full 160-symbol space,
        Table 4 and a short generalization run; --space both adds the paper's 124-symbol space (OUT/paper124/,
        summarised in OUT/summary.md), --full-generalization the whole benchmark, --scaling the scaling study.
        summary.md's wall time covers the whole command.
        """
        import contextlib
        import dataclasses
        import time

        started, cpu_started = time.perf_counter(), _cpu_seconds()
        load_started = _load()
        part_seconds: dict[str, float] = {}

        from lpmtool.heartbeat import _tracked

        with _tracked("starting: loading the experiments (scikit-learn, pandas, PyBullet)", 1):  # (named for
            from lpmtool.errors import BadInput  # the progress lines: a loaded machine takes tens of seconds)
            from lpmtool.experiments import EvalSettings, load_toolkit, run_eval, write_results
            from lpmtool.experiments.progress import Reporter, RichReporter

        if space not in ("full", "paper", "both"):
            raise BadInput(f"--space must be full, paper or both, not {space!r}")
        settings = EvalSettings.quick_run(seed) if quick else EvalSettings.full(seed)
        if noise != "none":
            from lpmtool.world.noise import check_noise_model

            check_noise_model(noise)
            settings = dataclasses.replace(settings, noise=noise)
        import shutil

        from lpmtool.experiments.run_folder import RunFolder, stage_path, stop_on_signals

        if execution and not os.environ.get("LPMTOOL_TOOLKIT"):  # Table 4 runs the production models: checked
            from lpmtool.shipped import models_folder  # now (one line, exit 2), never trained behind the user

            models_folder(None)
        final = out
        run_folder = None
        try:
            with stop_on_signals(lambda: f"{final} holds the new run (the signal came as it was swapped in)"
                                 if run_folder is not None and run_folder.committed else f"{final} keeps the previous run"):
                # everything is written into a staging folder, swapped in at the end (made inside the block, so
                # a signal as soon as it exists is handled like any other)
                run_folder = RunFolder(final)
                out = run_folder.stage
                custom = bool(os.environ.get("LPMTOOL_TOOLKIT"))  # env LPMTOOL_TOOLKIT=module:callable: another stack
                spaces = ["full"] if custom else (["full", "paper"] if space == "both" else [space])
                runs = {}
                for sp in spaces:
                    part_started = time.perf_counter()
                    toolkit = load_toolkit(space=sp)
                    if as_json:
                        runs[sp] = run_eval(toolkit, settings, jobs=jobs, dask_address=dask,
                                            with_scaling=with_scaling and sp == spaces[0],
                                            with_execution=execution and not custom and sp == spaces[0], reporter=Reporter())
                    else:
                        if len(spaces) > 1:
                            typer.echo(f"perceptual space: {sp} ({_SPACE_SIZE[sp]} symbols)")
                        with RichReporter() as reporter:
                            runs[sp] = run_eval(toolkit, settings, jobs=jobs, dask_address=dask,
                                                with_scaling=with_scaling and sp == spaces[0],
                                                with_execution=execution and not custom and sp == spaces[0],
                                                reporter=reporter)
                    part_seconds[f"{sp} space"] = time.perf_counter() - part_started
                main = runs[spaces[0]]
                paths = write_results(main, out)
                if noise != "none" and not custom:  # the same protocol on the clean renders, for the side-by-side section
                    clean_settings = dataclasses.replace(settings, noise="none")
                    if not as_json:
                        typer.echo(f"perceptual space: {spaces[0]}, clean renders (beside {noise})")
                    part_started = time.perf_counter()
                    with (RichReporter() if not as_json else contextlib.nullcontext(Reporter())) as reporter:
                        clean = run_eval(load_toolkit(space=spaces[0]), clean_settings, jobs=jobs, dask_address=dask,
                                         with_scaling=False, with_execution=False, reporter=reporter)
                    part_seconds["clean renders"] = time.perf_counter() - part_started
                    paths += write_results(clean, out / "clean")
                    paths.append(_append_noise_section(out / "summary.md", clean, main, noise))
                if "paper" in runs and len(runs) > 1:
                    paths += write_results(runs["paper"], out / "paper124")
                    paths.append(_append_space_section(out / "summary.md", runs))
                gen = None
                if generalization and not custom:
                    from lpmtool.experiments import generalization as gen_bench

                    part_started = time.perf_counter()
                    say = (lambda m: None) if as_json else (lambda m: print(f"lpmtool: {m}", file=sys.stderr, flush=True))
                    short = quick or not full_generalization
                    with (RichReporter() if not as_json else contextlib.nullcontext(Reporter())) as reporter:
                        gen = gen_bench.run_generalization(
                            bench_scenes=gen_bench.SHORT_BENCH_SCENES if short else gen_bench.BENCH_SCENES,
                            train_scenes=gen_bench.SHORT_TRAIN_SCENES if short else None,
                            pile_scenes=gen_bench.SHORT_PILE_SCENES if short else gen_bench.PILE_SCENES, progress=say,
                            reporter=reporter)
                    part_seconds["generalization" + (" (short)" if short else "")] = time.perf_counter() - part_started
                    paths += _write_generalization(out, gen)
                if dialogue and not custom:
                    part_started = time.perf_counter()
                    paths += _write_dialogue(out, 40 if (quick or not full_generalization) else 200, seed)
                    part_seconds["dialogue"] = time.perf_counter() - part_started
                clutter = None
                if clutter_piles and not custom:
                    part_started = time.perf_counter()
                    clutter = _clutter_piles(out, clutter_piles, execution=execution)
                    paths += clutter[1]
                    part_seconds["clutter piles"] = time.perf_counter() - part_started
                command = {"wall_s": round(time.perf_counter() - started, 2),
                           "cpu_s": round(_cpu_seconds() - cpu_started, 2),
                           "parts_s": {k: round(v, 2) for k, v in part_seconds.items()},
                           "load_average": [load_started, _load()]}
                _finish_summary(out, command)
                files = [str(p.relative_to(out)) for p in paths]
                run_folder.commit()
        finally:
            if run_folder is not None:
                run_folder.discard()
            else:  # a signal while the staging folder was being made
                shutil.rmtree(stage_path(final), ignore_errors=True)
        out = final
        if as_json:
            emit_json({"out": str(out), "files": files,
                       "headline": main.headline(), "wall_time_s": command["wall_s"], "cpu_time_s": command["cpu_s"],
                       "spaces": {sp: r.headline() for sp, r in runs.items()},
                       "clutter_piles": None if clutter is None else clutter[0]["summary"],
                       "generalization": None if gen is None else {
                           "adaptive": gen.overall("adaptive"), "complete": gen.overall("complete"),
                           "table": gen.table(),
                           "piles": None if gen.piles is None else {
                               "adaptive": gen.piles.overall("adaptive"), "complete": gen.piles.overall("complete"),
                               "table": gen.piles.table()}}})
            return
        if clutter is not None:
            from lpmtool.evaluation.clutter import markdown as clutter_markdown

            typer.echo("clutter piles (complete perception, benchmark piles never trained on):")
            typer.echo(clutter_markdown(clutter[0]))
        if gen is not None:
            typer.echo("generalization (constructions held out of training, unseen scenes):")
            typer.echo(gen.markdown())
        for sp, r in runs.items():
            if len(runs) > 1:
                typer.echo(f"perceptual space: {sp} ({_SPACE_SIZE[sp]} symbols)")
            _print_report(r, out if sp == spaces[0] else out / "paper124")


_SPACE_SIZE = {"full": 160, "paper": 124}


def _cpu_seconds() -> float:
    """CPU seconds of this process and of the children it has waited for (the sweeps' workers, once reaped)."""
    import resource

    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _load() -> float | None:
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:  # pragma: no cover - a platform without load averages
        return None


def _finish_summary(out: Path, command: dict) -> None:
    """summary.md's wall-time line and results.json made to cover the whole command (every space, the clean
    renders, the generalization benchmark), with its CPU time and the machine's load at its start and end."""
    import json

    from lpmtool.atomic import atomic_write_text

    parts = ", ".join(f"{k} {v:.1f} s" for k, v in command["parts_s"].items())
    loads = " → ".join("?" if x is None else f"{x:.1f}" for x in command["load_average"])
    line = (f"- Wall time: {command['wall_s']:.1f} s ({command['wall_s'] / 60:.1f} min) for the whole command"
            f"{f' ({parts})' if parts else ''}; CPU time {command['cpu_s']:.1f} s (this process and the workers "
            f"it reaped); load average {loads}")
    summary = out / "summary.md"
    if summary.exists():
        text = summary.read_text(encoding="utf-8").splitlines()
        first = next((i for i, t in enumerate(text) if t.startswith("- Wall time:")), None)
        if first is not None:
            # the experiments' own time (and the parallel backend) stays beside it, on the next line
            text[first] = line + "\n" + text[first].replace("- Wall time:", "- Of which the experiments of this "
                                                              "space:", 1)
        else:
            text.append(line)
        atomic_write_text(summary, "\n".join(text) + "\n")
    results = out / "results.json"
    if results.exists():
        doc = json.loads(results.read_text(encoding="utf-8"))
        doc["command"] = command
        atomic_write_text(results, json.dumps(doc, indent=1) + "\n")


def _clutter_piles(out: Path, count: int, repeats: int = 1, *, execution: bool = True,
                   table_limit: int | None = None) -> tuple[dict, list[Path]]:
    """Complete perception scored on the first `count` clutter benchmark piles: clutter.md / clutter.json and a
    section of summary.md (`lpmtool.evaluation.clutter`; benchmarks/clutter.py runs all 30); then Tables 1-4 on
    the piles' generated instructions (`lpmtool.experiments.pile_tables`: pile_tables.md / .json and a section
    of summary.md; Table 4 when `execution`; `table_limit`: only that many instructions)."""
    import json

    from lpmtool.atomic import atomic_write_text
    from lpmtool.evaluation.clutter import evaluate_piles, markdown
    from lpmtool.experiments import pile_tables
    from lpmtool.world.clutter_sets import bench_ids

    ids = bench_ids()[:count]
    result = evaluate_piles(ids, repeats)
    tables = pile_tables.run_pile_tables(count, execution=execution, limit=table_limit)
    tables_md = pile_tables.markdown(tables)
    result["tables"] = {"summary": tables["summary"], "table4": tables.get("table4")}
    table = markdown(result)
    text = (f"# Clutter piles\n\nComplete perception on the benchmark piles {ids[0]}..{ids[-1]} (objects lying, "
            "leaning, touching; never trained on), scored against the simulator's ground truth; "
            "`benchmarks/clutter.py` runs all 30 and prints every pile.\n\n" + table + "\n")
    written = [atomic_write_text(out / "clutter.md", text),
               atomic_write_text(out / "clutter.json", json.dumps(result, indent=1, default=str) + "\n"),
               atomic_write_text(out / "pile_tables.md", "# Tables 1-4 on the clutter piles\n\n" + tables_md + "\n"),
               atomic_write_text(out / "pile_tables.json", json.dumps(tables, indent=1, default=str) + "\n")]
    summary = out / "summary.md"
    if summary.exists():
        written.append(atomic_write_text(summary, summary.read_text(encoding="utf-8") + "\n## Clutter piles\n\n"
                                         + table + "\n\n" + tables_md + "\n"))
    return result, written


def _write_dialogue(out: Path, n: int, seed: int) -> list[Path]:
    """dialogue.md / .json (`lpmtool.experiments.dialogue`), and its table appended to summary.md."""
    import json

    from lpmtool.atomic import atomic_write_text
    from lpmtool.experiments.dialogue import dialogue_table, run_dialogue
    from lpmtool.grounder import Grounder

    res = run_dialogue(Grounder(), ambiguous=n, unambiguous=n, seed=seed)
    summary = res.summary()
    table = dialogue_table(summary)
    text = ("# Dialogue\n\nA simulated user answers the questions of the production models on generated instructions "
            f"over {summary['scenes']} benchmark scenes no model trained on (lpmtool/experiments/dialogue.py): "
            "ambiguous ones end right when the final constraints are the ones the user meant; on unambiguous ones a "
            "question was needless.\n\n" + table + "\n")
    written = [atomic_write_text(out / "dialogue.md", text),
               atomic_write_text(out / "dialogue.json", json.dumps(
                   {"summary": summary, "dialogues": [d.__dict__ for d in res.dialogues]}, indent=1) + "\n")]
    summary_md = out / "summary.md"
    if summary_md.exists():
        written.append(atomic_write_text(summary_md, summary_md.read_text(encoding="utf-8") + "\n## Dialogue\n\n"
                                         + table + "\n"))
    return written


def _write_generalization(out: Path, gen) -> list[Path]:  # noqa: ANN001
    """generalization.md / .json, and its table appended to summary.md."""
    import json

    from lpmtool.atomic import atomic_write_text

    text = ("# Generalization\n\nModels trained on the shipped corpus plus the generated training corpus without "
            f"the held-out construction types ({', '.join(gen.held_out)}; {gen.train_instructions} instructions), "
            "tested through the whole chain on generated instructions over scenes no model trained on. "
            "`reference:nothing` / `reference:ambiguous`: a singular definite that matches nothing / several "
            "objects (right = that status; for ambiguous, every offered alternative re-checked to ground to "
            f"exactly its candidate: {gen.alternatives_ok}/{gen.alternatives_checked}). *Perfect perception*: the "
            "same SG model and reference semantics on a world model built from the scene's ground truth (a "
            "diagnostic of the evaluation, which no model sees): the errors left there are the language side's, "
            "the rest are perception's. The same models are also tested on generated instructions over the clutter "
            "benchmark piles (scenes/piles/, objects lying, leaning, touching).\n\n" + gen.markdown() + "\n")
    summary = out / "summary.md"
    written = [atomic_write_text(out / "generalization.md", text),
               atomic_write_text(out / "generalization.json", json.dumps(gen.to_dict(), indent=1) + "\n")]
    if summary.exists():
        written.append(atomic_write_text(summary, summary.read_text(encoding="utf-8") + "\n## Generalization\n\n"
                                         + gen.markdown() + "\n"))
    return written


def _append_space_section(summary: Path, runs: dict) -> Path:  # noqa: ANN001
    """summary.md of the full space, with the same headline measured in the paper's 124-symbol space."""
    from lpmtool.atomic import atomic_write_text

    rows = ["", "## Both perceptual spaces", "",
            "The same protocol in the full space (160 symbols: nouns name their kinds, `ld:cup|gear|cube|ball`) "
            "and in the paper's 124-symbol space (nouns are geometry classes; tables in `paper124/`).", "",
            "| headline | full (160) | paper (124) | paper's paper |", "|---|---|---|---|"]
    h = {sp: r.headline() for sp, r in runs.items()}
    for key, name, fmt, theirs in _HEADLINE_ROWS:
        rows.append(f"| {name} | {fmt.format(h['full'][key])} | {fmt.format(h['paper'][key])} | {theirs} |")
    return atomic_write_text(summary, summary.read_text(encoding="utf-8") + "\n".join(rows) + "\n")


_HEADLINE_ROWS = (("perception_ratio", "perception ratio T4/(T1+T2)", "{:.2f}", "4.19"),
                  ("sg_ratio", "per-phrase SG ratio T5/T3", "{:.2f}", "9.30"),
                  ("lpm_loo_accuracy", "LPM held-out accuracy", "{:.1%}", "84%"),
                  ("sg_accuracy_adaptive", "SG accuracy on Υ*", "{:.1%}", "66%"),
                  ("sg_accuracy_complete", "SG accuracy on Υ", "{:.1%}", "63%"))


def _append_noise_section(summary: Path, clean, noisy, noise: str) -> Path:  # noqa: ANN001
    """summary.md of the noisy run, with the same headline measured on the clean renders (tables in `clean/`)."""
    from lpmtool.atomic import atomic_write_text

    rows = ["", "## Clean and noisy", "",
            f"The same protocol on the clean renders and through the {noise} depth-noise model (this folder; the "
            "clean run's tables in `clean/`). The SG models train on clean world models in both.", "",
            f"| headline | clean | {noise} | paper's paper |", "|---|---|---|---|"]
    hc, hn = clean.headline(), noisy.headline()
    for key, name, fmt, theirs in _HEADLINE_ROWS:
        rows.append(f"| {name} | {fmt.format(hc[key])} | {fmt.format(hn[key])} | {theirs} |")
    return atomic_write_text(summary, summary.read_text(encoding="utf-8") + "\n".join(rows) + "\n")


def _print_report(results, out: Path) -> None:  # noqa: ANN001
    from rich.console import Console
    from rich.table import Table

    h = results.headline()
    table = Table(title=f"lpmtool eval ({results.wall_time_s:.0f} s)", show_lines=False)
    for col in ("headline", "ours", "paper"):
        table.add_column(col)
    b = results.bounds or {}

    def against_bound(value: float, bound: float | None) -> str:  # "2.39 (bound 2.90, 82%)"
        if bound is None or not math.isfinite(bound) or bound <= 0:
            return f"{value:.2f}"
        return f"{value:.2f} (bound {bound:.2f}, {100 * value / bound:.0f}%)"

    table.add_row("perception ratio T4/(T1+T2)", against_bound(h['perception_ratio'], b.get("perception_bound")),
                  "4.19")
    table.add_row("SG ratio T5/T3 (per phrase)", against_bound(h['sg_ratio'], b.get("sg_bound")), "9.30")
    table.add_row(f"LPM {results.settings.held_out_label} accuracy", f"{100 * h['lpm_loo_accuracy']:.0f}%", "84%")
    table.add_row("SG accuracy on Υ* / Υ", f"{100 * h['sg_accuracy_adaptive']:.0f}% / "
                  f"{100 * h['sg_accuracy_complete']:.0f}%", "66% / 63%")
    if "adaptive_growth" in h:
        table.add_row("growth adaptive / complete (scaling)", f"{h['adaptive_growth']:.2f}× / "
                      f"{h['complete_growth']:.2f}×", "—")
    if "task_success_adaptive" in h:
        table.add_row("task success adaptive / complete (Table 4)", f"{100 * h['task_success_adaptive']:.0f}% / "
                      f"{100 * h['task_success_complete']:.0f}%", "—")
    console = Console()
    console.print(table)
    console.print(f"results in {out}/ (table1-3.md/.csv, figure4.png, summary.md, results.json)")
