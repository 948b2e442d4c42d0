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
        scene: str = typer.Argument(..., help="Scene id (e.g. scene01), or an observation folder (rgb.png, "
                                    "depth.png, camera.json)."),
        complete: bool = typer.Option(False, "--complete", help="Run every independent element on every "
                                      "candidate (Υ): 28 in the full space, 24 in the paper's."),
        symbols: str = typer.Option(None, "--symbols", help="Comma-separated perceptual symbols, e.g. "
                                    "'pd:6dof|gd:sphere,cd:blue' (adaptive, Υ*)."),
        noise: str = typer.Option("none", "--noise", help="Depth-noise model applied to the frame first: none, "
                                  "kinect or realsense."),
        seed: int = typer.Option(0, "--seed", help="Seed of the depth noise."),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Perceive a scene's (or a folder's) RGB-D observation under a configuration; print the world model
        and timings."""
        from lpmtool.errors import BadInput
        from lpmtool.world.noise import check_noise_model

        if complete == (symbols is not None):
            raise BadInput("give exactly one of --complete or --symbols S1,S2,...")
        check_noise_model(noise)
        from lpmtool.symbols import parse_symbols

        configuration: Any = "complete" if complete else parse_symbols(symbols)
        if not complete and not configuration:
            raise BadInput("--symbols holds no perceptual symbol")
        from lpmtool.observation_io import load_observation
        from lpmtool.perception import Pipeline

        obs, _, note = load_observation(scene, noise=noise, seed=seed)
        wm = Pipeline().perceive(obs, configuration)
        if as_json:
            emit_json({**wm.to_dict(), "note": note})
        else:
            if note:
                typer.echo(f"note: {note}")
            print_world_model(wm)

    perception_app = typer.Typer(help="Train and evaluate the perception elements.", no_args_is_help=True)

    @perception_app.command("train")
    def train(
        seed: int = typer.Option(0, "--seed", help="Seed of the training scenes and the network."),
        scenes: int = typer.Option(200, "--scenes", min=1,  # label_training.DEFAULT_SCENES
                                   help="How many generated tidy training scenes to render."),
        clutter: int = typer.Option(60, "--clutter", min=0,  # label_training.DEFAULT_CLUTTER
                                    help="How many settled clutter piles (clutter_sets.TRAIN_SEEDS) to add."),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Train the label MLP on crops of generated scenes (never the corpus scenes) and save it to models/."""
        from lpmtool.evaluation.label_training import train_label_model

        _, info = train_label_model(seed=seed, n_scenes=scenes, clutter=clutter)
        if as_json:
            emit_json(info)
            return
        typer.echo(f"label MLP: {info['crops']} crops from {info['scenes']} scenes and {info['clutter_piles']} "
                   f"piles (seed {seed}), "
                   f"render+segment {info['render_s']:.1f}s, fit {info['fit_s']:.1f}s, "
                   f"held-out accuracy {info['heldout_accuracy']:.3f} on {info['heldout_crops']} crops")
        typer.echo("classes: " + ", ".join(f"{k}={v}" for k, v in info["class_counts"].items()))
        typer.echo(f"saved {info['path']}")

    @perception_app.command("eval")
    def evaluate(
        scenes: str = typer.Option(None, "--scenes", help="Comma-separated scene ids (default: the corpus "
                                   "scenes)."),
        noise: str = typer.Option("none", "--noise", help="Also perceive each render through a depth-noise "
                                  "model (kinect or realsense) and show clean and noisy side by side."),
        seed: int = typer.Option(0, "--seed", help="Seed of the depth noise."),
        repeats: int = typer.Option(3, "--repeats", min=1, help="Timed complete runs per scene and condition "
                                    "(with --noise)."),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Per-element accuracy (precision/recall per symbol) and segmentation figures against ground truth."""
        from lpmtool.world.noise import check_noise_model

        check_noise_model(noise)
        ids = [s.strip() for s in scenes.split(",") if s.strip()] if scenes else None
        if ids:
            from lpmtool.world import load_spec

            for sid in ids:
                load_spec(sid)  # unknown scene -> exit 2 before any work
        if noise != "none":
            from lpmtool.evaluation.noise import evaluate_under_noise

            out = evaluate_under_noise(ids, noise=noise, seed=seed, repeats=repeats)
            if as_json:  # the noisy figures at the top level, the clean ones beside them
                emit_json({**out["noisy"], "noise": noise, "seed": seed, "clean": out["clean"],
                           "timing": out["timing"]})
                return
            print_side_by_side(out)
            return
        from lpmtool.evaluation.perception import evaluate as run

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
    pose = out.get("pose")
    if pose and pose["translation_mm"]["n"]:
        t, r = pose["translation_mm"], pose["rotation_deg"]
        rot = "-" if r["median"] is None else f"median {r['median']:.2f}°, p90 {r['p90']:.2f}° (n={r['n']})"
        typer.echo(f"pose (pd:6dof, symmetry-aware): translation median {t['median']:.2f} mm, p90 {t['p90']:.2f} mm "
                   f"(n={t['n']}); rotation {rot}")


def print_side_by_side(out: dict) -> None:
    """The clean and noisy figures of `evaluation.noise.evaluate_under_noise` in two columns."""
    clean, noisy, name = out["clean"], out["noisy"], out["noise"]
    rows: list[tuple[str, str, str]] = []

    def seg(t: dict) -> str:
        s = t["segmentation"]
        return f"{s['found']}/{s['visible']} ({s['rates']['found']:.1%})"

    rows.append(("objects found", seg(clean), seg(noisy)))
    for k in ("merged", "split", "spurious"):
        rows.append((k, str(clean["segmentation"][k]), str(noisy["segmentation"][k])))
    for fam, (c, n) in {f: (clean["families"].get(f), noisy["families"].get(f))
                        for f in ("cd", "gd", "ld", "rd", "bd", "pd")}.items():
        if c or n:
            rows.append((f"{fam} accuracy", f"{c['accuracy']:.3f}" if c else "-", f"{n['accuracy']:.3f}" if n else "-"))
    for k in sorted(set(clean.get("metrics", {})) | set(noisy.get("metrics", {}))):
        c, n = clean["metrics"].get(k), noisy["metrics"].get(k)
        rows.append((f"{k} (median)", f"{c['median']:.4f}" if c else "-", f"{n['median']:.4f}" if n else "-"))
    timing = out["timing"]
    ms = timing["complete_ms"]
    rows.append(("complete perception, ms (median of scenes)", f"{ms['clean']['median']:.1f}",
                 f"{ms['noisy']['median']:.1f}"))
    ratio = timing["ratio"]
    rows.append(("  noisy / clean (sum of scene medians)", "", f"{ratio:.2f}x" if ratio else "-"))
    for key in sorted(set(timing["filters_ms"]["clean"]) | set(timing["filters_ms"]["noisy"])):
        c, n = timing["filters_ms"]["clean"].get(key), timing["filters_ms"]["noisy"].get(key)
        rows.append((f"  filter {key.removesuffix('_s')}, ms", "-" if c is None else f"{c:.2f}",
                     "-" if n is None else f"{n:.2f}"))
    width = max(len(r[0]) for r in rows) + 2
    typer.echo(f"{'':<{width}}{'clean':>16}{name + ' (seed ' + str(out['seed']) + ')':>22}")
    for label, c, n in rows:
        typer.echo(f"{label:<{width}}{c:>16}{n:>22}")
