"""`lpmtool train` and `lpmtool ground`: the LPM and the SG model, end to end."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any

import typer

from lpmtool.commands._output import JSON_HELP, emit_json


def check_beam(beam: int | None) -> None:
    """`--beam`: 1 to `MAX_BEAM_WIDTH` (a one-line `BadInput` otherwise)."""
    from lpmtool.dcg.search import MAX_BEAM_WIDTH
    from lpmtool.errors import BadInput

    if beam is not None and not 1 <= beam <= MAX_BEAM_WIDTH:
        raise BadInput(f"--beam {beam}: must be 1 to {MAX_BEAM_WIDTH} (the models were trained with 4; the cost "
                       "grows faster than the beam)")


def _use_models_dir(models: Path | None, needs: tuple[str, ...] | None = None) -> Path:
    """The checked models folder (`lpmtool.shipped.models_folder`: a missing, empty or incomplete one is a
    one-line error naming `lpmtool train`), made the process's models folder so that perception's label network
    follows it. `needs`: the model files the command loads (default: all of them)."""
    from lpmtool import shipped

    folder = shipped.models_folder(models, shipped.MODEL_FILES if needs is None else needs)
    if models is not None:
        os.environ["LPMTOOL_MODELS"] = str(models)  # the perception label model follows it too
    return folder


def _ensure_label_model() -> None:
    """Load the label network, training it first when it is missing or stale (`load_or_train` says so)."""
    from lpmtool.evaluation.label_training import load_or_train

    load_or_train()


def _note_if_stale(folder: Path) -> None:
    from lpmtool.shipped import staleness_note

    note = staleness_note(folder)
    if note:
        print(f"lpmtool: note: {note}", file=sys.stderr)


def register(app: typer.Typer) -> None:
    @app.command("train")
    def train(
        models: Path = typer.Option(None, "--models", help="Models folder (default: models/ or $LPMTOOL_MODELS)."),
        sg_world: str = typer.Option("both", "--sg-world",
                                     help="World models the SG model trains on: complete, adaptive or both."),
        C: float = typer.Option(None, "--C", help="Inverse regularisation strength of both models' log-linear "
                                "factors (default: each model's own, see docs/MODELS.md)."),
        generated: int = typer.Option(None, "--generated", min=0, help="Generated scenes whose gold instructions "
                                      "are added to the shipped corpus (default: GENERATED_SCENES of "
                                      "lpmtool/training.py, the production models' setting; 0 = the "
                                      "shipped 100 alone)."),
        ship: bool = typer.Option(False, "--ship", help="After training, copy the models into the package "
                                  "(lpmtool/data/models/, with fingerprint.json): what a fresh clone starts from."),
        ship_only: bool = typer.Option(False, "--ship-only", help="Ship the models the folder already holds "
                                       "(no training; refused when they are stale)."),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Train the language-perception model and the symbol grounding model on the shipped corpus plus a
        generated gold corpus (built once and cached in .cache/generated/: the generator and the gold annotator
        over generated scenes, with constructions the 100 never show and absent or ambiguous references).

        The SG model learns on world models from complete perception of the corpus scenes plus, by default, the
        adaptive world model of each instruction under its gold configuration (object ids mapped from the
        annotations' true ids by pixel overlap). The perception label model is trained first if missing or
        stale. A fingerprint.json beside the models records what they were trained from (`ground` and `shell`
        note when the checkout has moved on); --ship also copies them into the package for fresh clones.
        """
        from lpmtool.errors import BadInput
        from lpmtool.training import GENERATED_SCENES, train_models

        if sg_world not in ("complete", "adaptive", "both"):
            raise BadInput(f"--sg-world must be complete, adaptive or both, not {sg_world!r}")
        from lpmtool import shipped

        if (ship or ship_only) and (sg_world != "both" or C is not None or generated is not None):
            raise BadInput("--ship ships the production models: leave --sg-world, --C and --generated at their "
                           "defaults")
        folder = _use_models_dir(models, needs=shipped.MODEL_FILES if ship_only else ())
        if ship_only:
            shipped.ship(folder, log=None if as_json else _progress_line)
            if as_json:
                emit_json({"shipped": str(shipped.SHIPPED_DIR), "files": list(shipped.MODEL_FILES)})
            return
        _ensure_label_model()
        summary = train_models(folder, sg_world=sg_world, C=C,
                               generated_scenes=GENERATED_SCENES if generated is None else generated,
                               progress=None if as_json else _progress_line)
        shipped.write_fingerprint(folder, sg_world=sg_world, C=C, generated_scenes=generated)
        if ship:
            summary["shipped"] = str(shipped.ship(folder, log=None if as_json else _progress_line).parent)
        if as_json:
            emit_json(summary)
            return
        lpm, sg = summary["lpm"], summary["sg"]
        typer.echo(f"LPM  {lpm['path']}  {summary['instructions']} instructions, {lpm['examples']} examples, "
                   f"{lpm['features']} features, trained in {lpm['training_s']:.2f} s")
        typer.echo(f"SG   {sg['path']}  on {sg['world_models']} world models, {sg['examples']} examples, "
                   f"{sg['features']} features, trained in {sg['training_s']:.2f} s "
                   f"(+ {sg['perception_s']:.1f} s perception)")

    @app.command("ground")
    def ground(
        scene: str = typer.Argument(..., help="Scene id (e.g. scene01), or a folder with rgb.png, depth.png and "
                                    "camera.json (a real sensor's frame, or `lpmtool scenes render --save`)."),
        text: str = typer.Argument(..., help='The instruction, e.g. "pick up the leftmost blue gear".'),
        complete: bool = typer.Option(False, "--complete", help="Complete perception (T4, T5) instead of adaptive."),
        noise: str = typer.Option("none", "--noise", help="Depth-noise model on the observation: none, kinect or "
                                  "realsense (seeded by --seed)."),
        seed: int = typer.Option(0, "--seed", help="Seed of the depth-noise model."),
        beam: int = typer.Option(None, "--beam", help="Beam width of both models, 1 to 64 (default: as trained, 4; "
                                  "the cost grows faster than the beam: 64 takes about 20x as long as 4)."),
        models: Path = typer.Option(None, "--models", help="Models folder (default: models/ or $LPMTOOL_MODELS)."),
        png: Path = typer.Option(None, "--png", help="Also draw the answer on the scene: every world-model object "
                                 "outlined and labelled c11 (o12), the referent highlighted, a place as an arrow "
                                 "to its landmark (a PNG of the observation's size)."),
        grammar: str = typer.Option("extended", "--grammar", help="Grammar of the text: extended (what a person "
                                    "types: plurals, synonyms, pronouns) or paper (the appendix)."),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Parse, infer the perceptual symbols (LPM, T1), perceive adaptively (T2) or completely (T4), ground
        the instruction in the world model (SG, T3 or T5) and check its references.

        Status: grounded (the constraints), ambiguous (the candidates and a clarifying question whose every
        alternative grounds to exactly one of them) or nothing (which phrase matches nothing). Objects are
        printed with their world-model id and, in a simulated scene, the ground-truth id the perception
        evaluator matches them to: c11 (o12). On first use it copies the shipped trained models into models/
        (saying so); it notes when they are stale against the corpus or the feature code.
        """
        check_beam(beam)
        if png is not None:
            from lpmtool.atomic import check_output_file

            check_output_file(png, ".png", "the picture", "--png")  # before any work
        t_import = time.perf_counter()
        from lpmtool.evaluation.matching import TrueIds
        from lpmtool.grounder import Grounder, Observations
        from lpmtool.language import parse_phrases

        import_s = time.perf_counter() - t_import
        t0 = time.perf_counter()
        observations = Observations()
        source = observations.load(scene, noise, seed)  # bad scene/folder -> BadInput first
        observation_s = time.perf_counter() - t0
        phrases = parse_phrases(text, grammar)
        folder = _use_models_dir(models)
        _note_if_stale(folder)
        grounder = Grounder(folder, beam_width=beam, grammar=grammar, observations=observations)
        result = grounder.ground(source, phrases, complete=complete, true_ids=TrueIds())
        result.timings["import_s"] = import_s
        result.timings["observation_s"] = observation_s
        if source.note:
            print(f"lpmtool: note: {source.note}", file=sys.stderr)
        picture = None
        if png is not None:
            from lpmtool import picture as drawing

            picture = drawing.save(result, source.observation, png)
        if as_json:
            emit_json(result.to_json() | ({"png": str(picture)} if picture else {}))
            return
        print_result(result)
        if picture:
            typer.echo(f"picture       {picture}")


def _progress_line(message: str) -> None:
    print(f"lpmtool: {message}", file=sys.stderr, flush=True)


def print_result(result: Any, echo: Any = None) -> None:
    """The text form of a `GroundResult` (ids as ``c11 (o12)``, with the pose where one was computed), one line
    at a time through `echo` (default: stdout)."""
    import numpy as np

    echo = echo or typer.echo

    t = result.timings
    complete = result.mode == "complete"
    sg_key, perc_key = ("t5", "t4") if complete else ("t3", "t2")
    wm = result.world_model

    def named(object_id: str) -> str:
        true = result.true_id(object_id)
        return f"{object_id} ({true})" if true else object_id

    echo(f"instruction   {result.text}")
    echo(f"Γ^P (LPM)     {', '.join(result.perceptual_symbols) or '(none)'}")
    echo(f"world model   {result.mode}: {len(wm.objects)} of {wm.candidates} candidates; "
               f"Γ^S has {result.symbol_space_size} symbols")
    for o in wm.objects:
        props = [f"{k}={o.properties[k]}" for k in ("color", "geometry", "label", "region") if k in o.properties]
        if "position" in o.properties:
            props.append("at (" + ", ".join(f"{v:+.3f}" for v in np.asarray(o.properties["position"])) + ") m")
        if "orientation" in o.properties:
            props.append("q=(" + ", ".join(f"{v:+.2f}" for v in np.asarray(o.properties["orientation"])) + ")")
        echo(f"  {named(o.id):<12} {', '.join(props)}")
    echo(f"status        {result.status}")
    from lpmtool.symbols import parse_task_symbol

    # every id in a constraint annotated with its true id: pick(c11=o12)
    shown = [parse_task_symbol(c).renamed(lambda o: f"{o}={result.true_id(o)}" if result.true_id(o) else o).name
             for c in result.constraints]
    echo(f"constraints   {', '.join(shown) or '(none)'}")
    if result.candidates:
        echo(f"candidates    {', '.join(named(c) for c in result.candidates)}")
    if result.clarification:
        echo(f"question      {result.clarification}")
    if result.message:
        echo(f"              {result.message}")
    echo(f"timings       T1 {t['t1_s'] * 1e3:.1f} ms, {perc_key.upper()} "
               f"{t[f'{perc_key}_s'] * 1e3:.1f} ms, {sg_key.upper()} {t[f'{sg_key}_s'] * 1e3:.1f} ms "
               f"({t[f'{sg_key}_per_phrase_s'] * 1e3:.2f} ms per phrase), end to end "
               f"{t['end_to_end_s'] * 1e3:.0f} ms" + (
                   f"; import {t['import_s'] * 1e3:.0f} ms, model load {t['load_s'] * 1e3:.0f} ms"
                   if "import_s" in t else ""))
