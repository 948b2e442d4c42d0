"""`lpmtool perceive` and `lpmtool perception train|eval`."""

from __future__ import annotations

from typing import Any

import typer

from lpmtool.commands._output import JSON_HELP, emit_json


def _fmt(v: Any) -> str:
    import numpy as np

    if isinstance(v, (list, tuple)) and v and isinstance(v[0], (np.ndarray, list, tuple)):
        return "(" + ", ".join(_fmt(x) for x in v[:2]) + (", R" if len(v) > 2 else "") + ")"
    if isinstance(v, (np.ndarray, list, tuple)):
        return "[" + " ".join(f"{float(x):.3f}" for x in np.ravel(v)) + "]"
    return str(v)


def print_world_model(wm) -> None:
    typer.echo(f"scene {wm.scene_id}: {len(wm.objects)} of {wm.candidates} candidates kept "
               f"(configuration: {', '.join(wm.configuration)})")
    shown = ("color", "geometry", "label", "region", "position", "orientation", "aabb", "obb")
    for o in wm.objects:
        props = "  ".join(f"{k}={_fmt(o.get(k))}" for k in shown if o.has(k))
        typer.echo(f"  {o.id:>4}  {props}")
    typer.echo("timings: " + "  ".join(f"{k}={v * 1000:.1f}ms" for k, v in wm.timings.items()))


def register(app: typer.Typer) -> None:
    @app.command("perceive")
    def perceive(
        scene: str = typer.Argument(..., help="Scene id (e.g. scene01)."),
        complete: bool = typer.Option(False, "--complete", help="Run all 24 elements on every candidate (Υ)."),
        symbols: str = typer.Option(None, "--symbols", help="Comma-separated perceptual symbols, e.g. "
                                    "'pd:6dof|gd:sphere,cd:blue' (adaptive, Υ*)."),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Perceive a scene's RGB-D observation under a configuration and print the world model and timings."""
        from lpmtool.errors import BadInput

        if complete == (symbols is not None):
            raise BadInput("give exactly one of --complete or --symbols S1,S2,...")
        from lpmtool.symbols import parse_symbols

        configuration: Any = "complete" if complete else parse_symbols(symbols)
        if not complete and not configuration:
            raise BadInput("--symbols holds no perceptual symbol")
        from lpmtool import world
        from lpmtool.perception import Pipeline

        obs = world.get_observation(scene)
        wm = Pipeline().perceive(obs, configuration)
        if as_json:
            emit_json(wm.to_dict())
        else:
            print_world_model(wm)

    perception_app = typer.Typer(help="Train and evaluate the perception elements.", no_args_is_help=True)

    @perception_app.command("train")
    def train(
        seed: int = typer.Option(0, "--seed", help="Seed of the training scenes and the network."),
        scenes: int = typer.Option(80, "--scenes", min=1, help="How many generated training scenes to render."),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Train the label MLP on crops of generated scenes (never the corpus scenes) and save it to models/."""
        from lpmtool.evaluation.label_training import train_label_model

        _, info = train_label_model(seed=seed, n_scenes=scenes)
        if as_json:
            emit_json(info)
            return
        typer.echo(f"label MLP: {info['crops']} crops from {info['scenes']} scenes (seed {seed}), "
                   f"render+segment {info['render_s']:.1f}s, fit {info['fit_s']:.1f}s, "
                   f"held-out accuracy {info['heldout_accuracy']:.3f} on {info['heldout_crops']} crops")
        typer.echo("classes: " + ", ".join(f"{k}={v}" for k, v in info["class_counts"].items()))
        typer.echo(f"saved {info['path']}")

    @perception_app.command("eval")
    def evaluate(
        scenes: str = typer.Option(None, "--scenes", help="Comma-separated scene ids (default: the corpus "
                                   "scenes)."),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Per-element accuracy (precision/recall per symbol) and segmentation figures against ground truth."""
        from lpmtool.evaluation.perception import evaluate as run

        ids = [s.strip() for s in scenes.split(",") if s.strip()] if scenes else None
        out = run(ids)
        if as_json:
            emit_json(out)
            return
        print_scores(out)

    app.add_typer(perception_app, name="perception")


def print_scores(out: dict) -> None:
    seg = out["segmentation"]
    r = seg["rates"]
    typer.echo(f"segmentation: {seg['found']}/{seg['visible']} visible objects found ({r['found']:.1%}), "
               f"merged {seg['merged']} ({r['merged']:.1%}), split {seg['split']} ({r['split']:.1%}), "
               f"spurious candidates {seg['spurious']}/{seg['candidates']}")
    typer.echo("family accuracy: " + "  ".join(f"{k}={v['accuracy']:.3f} (n={v['n']})"
                                                for k, v in out["families"].items()))
    typer.echo(f"{'symbol':<28}{'precision':>10}{'recall':>8}{'support':>9}{'accuracy':>10}")
    for name, s in out["symbols"].items():
        if "precision" in s:
            p = "-" if s["precision"] is None else f"{s['precision']:.3f}"
            rc = "-" if s["recall"] is None else f"{s['recall']:.3f}"
            typer.echo(f"{name:<28}{p:>10}{rc:>8}{s['support']:>9}")
        else:
            typer.echo(f"{name:<28}{'':>10}{'':>8}{s['n']:>9}{s['accuracy']:>10.3f}")
    for k, v in out.get("metrics", {}).items():
        typer.echo(f"  {k}: mean {v['mean']:.4f}, median {v['median']:.4f}")
