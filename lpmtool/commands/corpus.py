"""`lpmtool corpus build|validate|stats`."""

from __future__ import annotations

from pathlib import Path

import typer

from lpmtool.commands._output import JSON_HELP, emit_json

DIR_HELP = "Corpus directory (default: the project's corpus/, or $LPMTOOL_CORPUS)."


def register(app: typer.Typer) -> None:
    corpus_app = typer.Typer(help="Build, validate and summarise the instruction corpus (JSONL in corpus/).",
                             no_args_is_help=True)

    @corpus_app.command("build")
    def build(
        seed: int = typer.Option(0, "--seed", help="Random seed; the same seed gives the same corpus."),
        out: Path = typer.Option(None, "--out", help=DIR_HELP),
        scenes: int = typer.Option(None, "--scenes", min=1,
                                   help="Generate this many new scenes (written to OUT/scenes/) instead of using "
                                   "the committed scene01..scene10."),
        per_scene: int = typer.Option(10, "--per-scene", min=1, help="Instructions per scene."),
        objects: int = typer.Option(15, "--objects", min=5, max=100, help="Objects per generated scene."),
        force: bool = typer.Option(False, "--force", help="Overwrite an existing corpus in OUT."),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Generate unambiguous instructions from the grammar with their gold Γ^P and Γ^S annotations.

        Each instruction parses, resolves to exactly its intended objects in its scene under corpus/GUIDE.md,
        and its root Γ^P is sufficient and minimal. Annotator files in OUT are kept (they refer to instruction
        ids: rebuilding with another seed makes them stale, so that needs --force).
        """
        import sys

        from lpmtool.corpus.build import build_corpus
        from lpmtool.corpus.stats import corpus_stats, format_stats

        corpus = build_corpus(out, seed=seed, n_scenes=scenes, per_scene=per_scene, n_objects=objects,
                              force=force, progress=lambda m: print(m, file=sys.stderr))
        s = corpus_stats(corpus)
        if as_json:
            emit_json(s)
        else:
            typer.echo(format_stats(s))

    @corpus_app.command("validate")
    def validate(
        path: Path = typer.Argument(None, help=DIR_HELP),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Check every record: JSON Schema, parse == stored tree, symbols in their spaces, object ids in the
        scene, node addresses in the parse tree. The first problem is reported as file:line (exit 2)."""
        from lpmtool.corpus import load_corpus
        from lpmtool.corpus.validate import default_scene_objects
        from lpmtool.paths import corpus_dir

        resolve = default_scene_objects(path if path is not None else corpus_dir(), full_check=True)
        corpus = load_corpus(path, reparse=True, schema=True, scene_objects=resolve)
        result = {"ok": True, "path": str(corpus.path), "instructions": len(corpus),
                  "scenes": len(corpus.by_scene()), "annotators": corpus.annotators}
        if as_json:
            emit_json(result)
        else:
            ann = f", annotators: {', '.join(corpus.annotators)}" if corpus.annotators else ""
            typer.echo(f"ok: {len(corpus)} instructions over {result['scenes']} scenes, gold for both spaces"
                       f"{ann} ({corpus.path})")

    @corpus_app.command("stats")
    def stats(
        path: Path = typer.Argument(None, help=DIR_HELP),
        annotators: str = typer.Option(None, "--annotators",
                                       help="Comma-separated annotators to merge after gold (default: all; '' = "
                                       "gold only)."),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Counts per scene, grammar rules and words used, root Γ^P count histogram, symbol frequencies."""
        from lpmtool.corpus import load_corpus
        from lpmtool.corpus.stats import corpus_stats, format_stats

        names = None if annotators is None else [a for a in annotators.split(",") if a.strip()]
        s = corpus_stats(load_corpus(path, annotators=names))
        if as_json:
            emit_json(s)
        else:
            typer.echo(format_stats(s))

    app.add_typer(corpus_app, name="corpus")
