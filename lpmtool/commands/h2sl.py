"""`lpmtool h2sl eval DIR`: lpmtool's DCG on h2sl's manipulation corpus (docs/H2SL.md)."""

from __future__ import annotations

from pathlib import Path

import typer

from lpmtool.commands._output import JSON_HELP, emit_json

#: the largest `--seed` (numpy refuses a negative seed; 32 bits are plenty for a fold assignment)
MAX_SEED = 2**32 - 1


def check_options(*, beam: int, seed: int) -> None:
    """The bounded options, checked before the corpus is read: `--beam` 1 to `MAX_BEAM_WIDTH` (the search's cost
    grows faster than the beam), `--seed` 0 to `MAX_SEED`; otherwise a one-line `BadInput` (exit 2)."""
    from lpmtool.dcg.search import MAX_BEAM_WIDTH
    from lpmtool.errors import BadInput

    if not 1 <= beam <= MAX_BEAM_WIDTH:
        raise BadInput(f"--beam {beam}: must be 1 to {MAX_BEAM_WIDTH} (h2sl's default is 4)")
    if not 0 <= seed <= MAX_SEED:
        raise BadInput(f"--seed {seed}: must be 0 to {MAX_SEED}")


def register(app: typer.Typer) -> None:
    h2sl_app = typer.Typer(help="Head to head with h2sl (the reference C++ DCG): read its corpus, cross-validate.",
                           no_args_is_help=True)

    @h2sl_app.command("eval")
    def evaluate(
        directory: Path = typer.Argument(..., help="h2sl's corpus folder (data/training/manipulation_corpus: "
                                         "example_*.xml)."),
        folds: int = typer.Option(5, "--folds", help="Cross-validation folds, by world (2 .. number of worlds)."),
        seed: int = typer.Option(0, "--seed", help=f"Seed of the fold assignment and of training (0 to {MAX_SEED})."),
        beam: int = typer.Option(4, "--beam", help="Beam width, 1 to 64 (h2sl's default is 4)."),
        seed_lexicon: bool = typer.Option(True, "--seed-lexicon/--no-seed-lexicon",
                                          help="Use the seed lexicon of numerals, ordinals, relation and container "
                                          "words beside the learned one (lpmtool/h2sl/words.py)."),
        nonempty_root: bool = typer.Option(True, "--nonempty-root/--allow-empty-root",
                                           help="An empty root takes its single most likely candidate."),
        plural_container: bool = typer.Option(True, "--plural-container/--no-plural-container",
                                              help="A root of two or more blocks grounds to exactly one container "
                                              "over them, of its most likely type."),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Train on the folds' other worlds, ground each held-out example on its gold tree, and report root
        accuracy (the root's grounding set equals the gold set), complete-tree accuracy and the median
        inference time per phrase. Progress goes to stderr."""
        import sys

        from lpmtool.h2sl import cross_validate, read_corpus

        check_options(beam=beam, seed=seed)
        examples = read_corpus(directory)
        result = cross_validate(examples, folds=folds, seed=seed, beam_width=beam, seed_lexicon=seed_lexicon,
                                nonempty_root=nonempty_root, plural_container=plural_container, progress=lambda m: print(m, file=sys.stderr, flush=True)).summary()
        if as_json:
            emit_json(result)
            return
        typer.echo(f"{result['n']} examples, {result['folds']} folds by world (held out)")
        typer.echo(f"root accuracy      {100 * result['root_accuracy']:.1f}%")
        typer.echo(f"complete accuracy  {100 * result['complete_accuracy']:.1f}%")
        typer.echo(f"per phrase         {result['per_phrase_ms']:.2f} ms median "
                   f"({result['per_phrase_ms_mean']:.2f} ms mean; CPU {result['per_phrase_cpu_ms']:.2f} ms median)")
        typer.echo(f"training           {result['training_s_per_fold']:.1f} s per fold")
        typer.echo("root by example family: " + ", ".join(f"{k} {r}/{n}" for k, (r, n) in
                                                           result["root_by_family"].items()))
        typer.echo("wrong roots by family: " + ", ".join(f"{k} {v}" for k, v in
                                                          result["root_errors_by_family"].items()))

    app.add_typer(h2sl_app, name="h2sl")
