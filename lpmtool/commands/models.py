"""`lpmtool train` and `lpmtool ground`: the LPM and the SG model, end to end."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import typer

from lpmtool.commands._output import JSON_HELP, emit_json


def _use_models_dir(models: Path | None) -> Path:
    from lpmtool import paths

    if models is not None:
        os.environ["LPMTOOL_MODELS"] = str(models)  # the perception label model follows it too
    return paths.models_dir()


def _ensure_label_model() -> None:
    from lpmtool.perception.label import default_model_path, load_or_train

    if not default_model_path().exists():
        load_or_train()


def register(app: typer.Typer) -> None:
    @app.command("train")
    def train(
        models: Path = typer.Option(None, "--models", help="Models folder (default: models/ or $LPMTOOL_MODELS)."),
        sg_world: str = typer.Option("both", "--sg-world",
                                     help="World models the SG model trains on: complete, adaptive or both."),
        C: float = typer.Option(None, "--C", help="Inverse regularisation strength of both models' log-linear "
                                "factors (default: each model's own, see docs/MODELS.md)."),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Train the language-perception model and the symbol grounding model on the committed corpus.

        The SG model learns on world models from complete perception of the corpus scenes plus, by default, the
        adaptive world model of each instruction under its gold configuration (object ids mapped from the
        annotations' true ids by pixel overlap). The perception label model is trained first if missing.
        """
        from lpmtool.errors import BadInput
        from lpmtool.models.training import train_models

        if sg_world not in ("complete", "adaptive", "both"):
            raise BadInput(f"--sg-world must be complete, adaptive or both, not {sg_world!r}")
        folder = _use_models_dir(models)
        _ensure_label_model()
        summary = train_models(folder, sg_world=sg_world, C=C)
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
        scene: str = typer.Argument(..., help="Scene id, e.g. scene01."),
        text: str = typer.Argument(..., help='The instruction, e.g. "pick up the leftmost blue gear".'),
        complete: bool = typer.Option(False, "--complete", help="Complete perception (T4, T5) instead of adaptive."),
        beam: int = typer.Option(None, "--beam", min=1, help="Beam width of both models (default: as trained, 4)."),
        models: Path = typer.Option(None, "--models", help="Models folder (default: models/ or $LPMTOOL_MODELS)."),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Parse, infer the perceptual symbols (LPM, T1), perceive adaptively (T2) or completely (T4), and ground
        the instruction in the world model (SG, T3 or T5), printing the symbols, objects, constraints, timings.

        Without trained models it trains them first (saying so on stderr).
        """
        t_import = time.perf_counter()
        from lpmtool.language import parse_phrases
        from lpmtool.models.lpm import LanguagePerceptionModel
        from lpmtool.models.sg import SymbolGroundingModel
        from lpmtool.models.training import LPM_FILE, SG_FILE, train_models
        from lpmtool.perception import Pipeline
        from lpmtool.world import get_observation, load_spec
        from lpmtool.world_model import WorldModel

        import_s = time.perf_counter() - t_import
        load_spec(scene)  # unknown scene -> BadInput before any work
        phrases = parse_phrases(text)
        folder = _use_models_dir(models)
        if not (folder / LPM_FILE).exists() or not (folder / SG_FILE).exists():
            print(f"lpmtool: no trained models in {folder}; training them now (`lpmtool train`)...",
                  file=sys.stderr)
            _ensure_label_model()
            train_models(folder)
        t0 = time.perf_counter()
        lpm = LanguagePerceptionModel.load(folder / LPM_FILE)
        sg = SymbolGroundingModel.load(folder / SG_FILE)
        load_s = time.perf_counter() - t0
        pipeline = Pipeline()
        t0 = time.perf_counter()
        observation = get_observation(scene)
        observation_s = time.perf_counter() - t0

        t_start = time.perf_counter()
        inference = lpm.infer(phrases, beam_width=beam)
        symbols = inference.root
        if complete:
            world_model = pipeline.perceive(observation, "complete")
        elif symbols:
            world_model = pipeline.perceive(observation, symbols)
        else:
            print("lpmtool: the LPM inferred no perceptual symbol; the world model is empty", file=sys.stderr)
            world_model = WorldModel(scene_id=scene, objects=[], configuration=[], timings={"total_s": 0.0})
        grounding = sg.ground(phrases, world_model, beam_width=beam)
        end_to_end_s = time.perf_counter() - t_start

        per = grounding.timings["per_phrase_s"]
        sg_key, perc_key = ("t5", "t4") if complete else ("t3", "t2")
        timings = {"t1_s": inference.total_s, f"{perc_key}_s": world_model.timings.get("total_s", 0.0),
                   f"{sg_key}_s": grounding.timings["total_s"],
                   f"{sg_key}_per_phrase_s": sum(per) / len(per) if per else 0.0,
                   f"{sg_key}_phrases_s": dict(zip(grounding.timings["phrases"], per, strict=True)),
                   "end_to_end_s": end_to_end_s, "import_s": import_s, "load_s": load_s,
                   "observation_s": observation_s, "perception": dict(world_model.timings)}
        if as_json:
            emit_json({"scene": scene, "text": phrases.text, "mode": "complete" if complete else "adaptive",
                       "perceptual_symbols": symbols, "objects": [o.to_dict() for o in world_model.objects],
                       "constraints": grounding.constraints, "nodes": grounding.nodes,
                       "symbol_space_size": grounding.space_size, "message": grounding.message,
                       "timings": timings})
            return
        typer.echo(f"instruction   {phrases.text}")
        typer.echo(f"Γ^P (LPM)     {', '.join(symbols) or '(none)'}")
        typer.echo(f"world model   {'complete' if complete else 'adaptive'}: {len(world_model.objects)} of "
                   f"{world_model.candidates} candidates; Γ^S has {grounding.space_size} symbols")
        for o in world_model.objects:
            props = ", ".join(f"{k}={o.properties[k]}" for k in ("color", "geometry", "label", "region")
                              if k in o.properties)
            typer.echo(f"  {o.id:<5} {props}")
        typer.echo(f"constraints   {', '.join(grounding.constraints) or '(none)'}")
        if grounding.message:
            typer.echo(f"              {grounding.message}")
        typer.echo(f"timings       T1 {timings['t1_s'] * 1e3:.1f} ms, {perc_key.upper()} "
                   f"{timings[f'{perc_key}_s'] * 1e3:.1f} ms, {sg_key.upper()} {timings[f'{sg_key}_s'] * 1e3:.1f} ms "
                   f"({timings[f'{sg_key}_per_phrase_s'] * 1e3:.2f} ms per phrase), end to end "
                   f"{end_to_end_s * 1e3:.0f} ms; import {import_s * 1e3:.0f} ms, model load {load_s * 1e3:.0f} ms")
