"""`lpmtool scenes generate | list | render | show`: the table-top arrangements."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from lpmtool.commands._output import JSON_HELP, emit_json


def register(app: typer.Typer) -> None:
    scenes_app = typer.Typer(help="The table-top scenes: generate specs, list them, render and show them.",
                             no_args_is_help=True)

    @scenes_app.command("generate")
    def generate(
        seed: int = typer.Option(None, "--seed", help="Base seed (default 2017); the same seed gives the same "
                                 "specs bit for bit.", show_default=False),
        out: Path = typer.Option(None, "--out", help="Directory for the specs (default: the scenes directory).",
                                 file_okay=False, show_default=False),
        clutter: bool = typer.Option(False, "--clutter", help="Generate the clutter piles clutter01..clutter05 "
                                     "instead (15-20 objects dropped in random orientations, settled by "
                                     "physics; default seed 4242)."),
        count: int = typer.Option(None, "--count", help="With --clutter: N piles pile<S>..pile<S+N-1> of 10-25 "
                                  "objects from seeds S.. (--seed, default 10000: the training range "
                                  "10000-10999; the benchmark range 90000-90029 is scenes/piles/).",
                                  show_default=False),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Generate the 10 arrangements scene01..scene10 (complexities 15, 16, 17, 18, 20, twice each), or with
        --clutter the settled piles clutter01..clutter05, or with --clutter --count N piles of 10-25 objects
        (docs/WORLD.md: the training and benchmark seed ranges)."""
        from lpmtool.errors import BadInput
        from lpmtool.world import DEFAULT_SEED, generate_scenes, write_spec
        from lpmtool.world.clutter_sets import PILES_SUBDIR, TRAIN_SEEDS, generate_pile, pile_seeds
        from lpmtool.world.generate import CLUTTER_SEED, generate_clutter_scenes

        if count is not None and not clutter:
            raise BadInput("--count goes with --clutter (N generated piles)")
        default = TRAIN_SEEDS[0] if count is not None else CLUTTER_SEED if clutter else DEFAULT_SEED
        base = default if seed is None else seed
        if base < 0:
            raise BadInput(f"--seed must be non-negative, got {base}")
        if count is not None:
            seeds = pile_seeds(count, base)  # checked before any work
        start = time.perf_counter()
        if count is not None:
            from lpmtool.paths import scenes_dir

            out = out if out is not None else scenes_dir() / PILES_SUBDIR
            specs = []
            for s in seeds:
                specs.append(generate_pile(s))
                if not as_json:
                    typer.echo(f"{specs[-1].id}  {specs[-1].complexity:3d} objects", err=True)
        else:
            specs = generate_clutter_scenes(base) if clutter else generate_scenes(base)
        paths = [write_spec(s, out) for s in specs]
        elapsed = time.perf_counter() - start
        if as_json:
            emit_json({"seed": base, "seconds": round(elapsed, 3),
                       "scenes": [{"id": s.id, "complexity": s.complexity, "path": str(p)}
                                  for s, p in zip(specs, paths, strict=True)]})
            return
        for s, p in zip(specs, paths, strict=True):
            typer.echo(f"{s.id}  {s.complexity:3d} objects  {p}")
        typer.echo(f"generated {len(specs)} scenes (seed {base}) in {elapsed:.1f} s")

    @scenes_app.command("list")
    def list_(as_json: bool = typer.Option(False, "--json", help=JSON_HELP)) -> None:
        """List the scenes with their world complexity (number of objects): the corpus scenes, then the clutter
        scenes (clutter01..clutter05 and the benchmark piles)."""
        from lpmtool.world import list_clutter_scenes, list_scenes, load_spec

        specs = [load_spec(s) for s in list_scenes()]
        piles = [load_spec(s) for s in list_clutter_scenes()]
        if as_json:
            emit_json({"scenes": [{"id": s.id, "complexity": s.complexity, "description": s.description}
                                  for s in specs],
                       "clutter": [{"id": s.id, "complexity": s.complexity, "description": s.description}
                                   for s in piles]})
            return
        for s in specs:
            typer.echo(f"{s.id}  {s.complexity:3d}  {s.description}")
        if piles:
            typer.echo("clutter (not corpus scenes):")
        for s in piles:
            typer.echo(f"{s.id}  {s.complexity:3d}  {s.description}")

    @scenes_app.command("render")
    def render_(
        scene: str = typer.Argument(None, help="Scene id (scene03) or path to a spec file.", show_default=False),
        all_: bool = typer.Option(False, "--all", help="Render every scene."),
        force: bool = typer.Option(False, "--force", help="Render again even if the cache is current."),
        save: Path = typer.Option(None, "--save", help="Also write the observation as a folder (rgb.png, "
                                  "depth.png 16-bit, camera.json; see docs/PERCEPTION.md); with --all, one "
                                  "folder per scene inside it.", file_okay=False, show_default=False),
        noise: str = typer.Option("none", "--noise", help="Depth-noise model of the saved frame: none, kinect "
                                  "or realsense (docs/WORLD.md)."),
        seed: int = typer.Option(0, "--seed", help="Seed of the depth noise."),
        no_transform: bool = typer.Option(False, "--no-transform", help="Leave camera_to_robot out of "
                                          "camera.json (as for a sensor of unknown mounting)."),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Render scenes into the cache (.cache/renders); prints the time each took. --save writes the frame
        as an observation folder that `perceive`, `ground` and `shell` read like a real sensor's."""
        from lpmtool.errors import BadInput
        from lpmtool.world import list_scenes, load_spec
        from lpmtool.world.cache import check_render, ensure_rendered
        from lpmtool.world.noise import check_noise_model

        if all_ == (scene is not None):
            raise BadInput("give a SCENE or --all (not both)")
        check_noise_model(noise)
        if save is None and (noise != "none" or no_transform):
            raise BadInput("--noise and --no-transform apply to the frame written by --save DIR")
        ids = list_scenes() if all_ else [scene]
        specs = [load_spec(sid) for sid in ids]  # every id checked before any work
        rows = []
        for spec in specs:
            cached = not force and check_render(spec)  # a damaged file is not "cached": it is rendered again
            start = time.perf_counter()
            path = ensure_rendered(spec, force=force)
            row = {"id": spec.id, "complexity": spec.complexity, "path": str(path), "cached": cached,
                   "seconds": round(time.perf_counter() - start, 3)}
            if save is not None:
                row["saved"] = str(_save_frame(spec, save / spec.id if all_ else save, noise, seed,
                                               not no_transform))
            rows.append(row)
            if not as_json:
                note = "cached" if cached else f"{row['seconds']:.2f} s"
                saved = f"  -> {row['saved']}" if "saved" in row else ""
                typer.echo(f"{spec.id}  {spec.complexity:3d} objects  {note}  {path}{saved}")
        if as_json:
            emit_json({"renders": rows})

    @scenes_app.command("show")
    def show(
        scene: str = typer.Argument(..., help="Scene id (scene03) or path to a spec file."),
        png: Path = typer.Option(None, "--png", help="Write a PNG with the object ids drawn on it.",
                                 dir_okay=False, show_default=False),
        width: int = typer.Option(100, "--width", min=20, max=400, help="Preview width in terminal cells."),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Show a scene: a half-block preview with object ids and the object table, or a PNG (--png)."""
        from lpmtool.world import get_ground_truth, get_observation, load_spec
        from lpmtool.world.preview import annotate_png, half_block_lines

        spec = load_spec(scene)
        observation = get_observation(spec)
        truth = get_ground_truth(spec)
        labels = {}
        for i, o in enumerate(truth.objects):
            centre = truth.pixel_centroid(i)
            if centre is not None:
                labels[o.id] = centre
        if png is not None:
            path = annotate_png(observation.rgb, labels, png, scale=2)
            if as_json:
                emit_json({"id": spec.id, "png": str(path)})
            else:
                typer.echo(f"wrote {path}")
            return
        if as_json:
            emit_json({"id": spec.id, "complexity": spec.complexity,
                       "objects": [o.to_dict() for o in truth.objects]})
            return
        from rich.console import Console
        from rich.table import Table

        console = Console()
        for line in half_block_lines(observation.rgb, width, labels):
            console.print(line, no_wrap=True, crop=True)
        table = Table(title=f"{spec.id}: {spec.complexity} objects", show_edge=False)
        for col in ("id", "kind", "colour", "geometry", "region", "x", "y", "pixels"):
            table.add_column(col, justify="right" if col in ("x", "y", "pixels") else "left")
        for o in truth.objects:
            table.add_row(o.id, o.kind, o.color, o.geometry, o.region, f"{o.position[0]:+.3f}",
                          f"{o.position[1]:+.3f}", str(o.visible_pixels) + (" occluded" if o.occluded else ""))
        console.print(table)

    app.add_typer(scenes_app, name="scenes")


def _save_frame(spec, folder: Path, noise: str, seed: int, with_transform: bool) -> Path:
    """Write the scene's (cached) frame, with `noise` applied, as an observation folder."""
    from lpmtool.observation_io import RENDER_DEPTH_SCALE, SENSOR_DEPTH_SCALE, save_observation
    from lpmtool.world import get_observation
    from lpmtool.world.noise import apply_noise

    observation = apply_noise(get_observation(spec), noise, seed)
    return save_observation(observation, folder, scene=spec.id, with_transform=with_transform,
                            depth_scale=RENDER_DEPTH_SCALE if noise == "none" else SENSOR_DEPTH_SCALE,
                            noise=None if noise == "none" else {"model": noise, "seed": seed})
