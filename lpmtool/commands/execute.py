"""`lpmtool execute`: ground an instruction as `ground` does, then a simulated Panda carries out the constraints."""

from __future__ import annotations

from pathlib import Path

import typer

from lpmtool.commands._output import JSON_HELP, emit_json


def register(app: typer.Typer) -> None:
    @app.command("execute")
    def execute(
        scene: str = typer.Argument(..., help="Scene id (scene01, clutter02), path to a spec file, or an "
                                    "observation folder of a simulated scene (`lpmtool scenes render --save`)."),
        text: str = typer.Argument(..., help='The instruction, e.g. "pick up the green cup".'),
        complete: bool = typer.Option(False, "--complete", help="Complete perception (T4) instead of adaptive."),
        gif: Path = typer.Option(None, "--gif", help="Write the arm at work as an animated GIF (a name ending in .gif, "
                                 "in a folder that exists: the rule of ground --png).", show_default=False),
        models: Path = typer.Option(None, "--models", help="Models folder (default: models/ or $LPMTOOL_MODELS)."),
        grammar: str = typer.Option("extended", "--grammar", help="Grammar of the text: extended (what a person "
                                    "types: plurals, synonyms, pronouns) or paper (the appendix)."),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Ground TEXT in SCENE (parse, LPM, perception, SG, exactly as `lpmtool ground`), plan the motions from
        the world model only, let a Franka Panda with a suction cup carry them out in PyBullet, and judge the
        result with the simulator's ground truth (docs/EXECUTE.md). Exit 0 whether or not the task succeeded;
        the checks say why."""
        from lpmtool.commands.models import _use_models_dir
        from lpmtool.execute.run import execute as run
        from lpmtool.grounder import Grounder, Observations
        from lpmtool.language import parse_phrases

        if gif is not None:
            from lpmtool.atomic import check_output_file

            check_output_file(gif, ".gif", "the animation", "--gif")  # the same rule as ground --png
        observations = Observations()
        observations.load(scene)  # unknown scene or bad text -> exit 2 before loading anything
        parse_phrases(text, grammar)
        out = run(Grounder(_use_models_dir(models), grammar=grammar, observations=observations), scene, text,
                  complete=complete, gif=gif)
        if as_json:
            emit_json(out)
            return
        typer.echo(f"instruction   {out['text']}  ({out['mode']} perception, status {out['status']})")
        typer.echo(f"constraints   {', '.join(out['constraints']) or '(none)'}")
        for c in out["checks"]:
            typer.echo(f"  {'ok  ' if c['ok'] else 'FAIL'} {c['check']}: {c['reason']}")
        t = out["timings"]
        typer.echo(f"success       {'yes' if out['success'] else 'no'}   (grounding {t['grounding_s']:.2f} s, "
                   f"planning {t['planning_s'] * 1e3:.1f} ms, simulation {t['simulation_s']:.2f} s)")
        if out.get("gif"):
            typer.echo(f"wrote {out['gif']}")
