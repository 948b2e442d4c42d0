"""`lpmtool annotate` (the Textual TUI) and `lpmtool agree` (agreement between annotators, headless)."""

from __future__ import annotations

from pathlib import Path

import typer

from lpmtool.commands._output import JSON_HELP, emit_json

#: what the command says when a signal ended the TUI (SIGINT says "interrupted" through `lpmtool.cli`)
SIGNAL_WORDS = {143: "terminated (SIGTERM); every edit was saved", 129: "hung up (SIGHUP); every edit was saved"}


def register(app: typer.Typer) -> None:
    app.command("annotate")(annotate)
    app.command("agree")(agree)


def annotate(
    corpus_dir: Path | None = typer.Argument(None, help="Corpus directory (default: the project's corpus/)."),
    annotator: str | None = typer.Option(None, "--annotator", "-a",
                                         help="Your name: edits go to annotators/NAME.jsonl (default: login name)."),
    blank: bool = typer.Option(False, "--blank",
                               help="Start untouched instructions empty instead of from the rule-based "
                                    "pre-annotation (blind double annotation, for agreement studies)."),
    objects: Path | None = typer.Option(None, "--objects",
                                        help="A JSON file scene -> [{id, kind, color, geometry, region, position}] "
                                             "to use instead of rendering the scenes (no picture then)."),
    order: str = typer.Option("corpus", "--order",
                              help="Instruction order: corpus, or uncertainty (the trained LPM's least confident "
                                   "first, active learning; O or F10 switches in the app)."),
) -> None:
    """Review and correct the Γ^P and Γ^S groundings of every parse node, by keyboard (F1 or ? lists the keys).

    Every edit is saved at once to CORPUS_DIR/annotators/NAME.jsonl; a second annotate on the same file is
    refused; an invalid corpus shows `file:line: what is wrong`.
    """
    from lpmtool.annotate_core.session import ORDERS
    from lpmtool.errors import BadInput, WorkFailed

    if order not in ORDERS:
        raise BadInput(f"--order {order!r}: use one of {', '.join(ORDERS)}")
    if corpus_dir is not None and not corpus_dir.is_dir():  # one line before the TUI, terminal or not
        raise BadInput(f"{corpus_dir}: no such corpus folder" if not corpus_dir.exists() else
                       f"{corpus_dir}: not a folder (give the corpus folder, with instructions.jsonl in it)")
    _check_annotator_file(corpus_dir, annotator)  # before the TUI: one line and exit 2, not a screen
    from lpmtool.annotate import create_app

    kwargs = {}
    if objects is not None:
        from lpmtool.annotate_core.scene import StaticScenes

        try:
            scenes = StaticScenes.from_json(objects)
        except (OSError, ValueError, KeyError) as exc:
            raise BadInput(f"{objects}: not a scene objects file ({exc})") from None
        kwargs = {"scenes": scenes, "scene_objects": scenes.scene_objects}
    app = create_app(corpus_dir, annotator, blank=blank, order=order, **kwargs)
    code = app.run()
    if app.error:
        raise BadInput(app.error)
    if code == 130:  # SIGINT: the command line says "interrupted" (and what was lost, if anything)
        if app.exit_message:
            typer.echo(f"lpmtool: {app.exit_message}", err=True)
        raise typer.Exit(130)
    if code in SIGNAL_WORDS:  # SIGTERM, SIGHUP: saved, the terminal restored; one line says why it ended
        import contextlib

        with contextlib.suppress(OSError):  # after a hang-up the terminal may be gone
            typer.echo(f"lpmtool: {app.exit_message or SIGNAL_WORDS[code]}", err=True)
        raise typer.Exit(code)
    if app.exit_message:
        raise WorkFailed(app.exit_message)
    if code:
        raise typer.Exit(code)


def _check_annotator_file(corpus_dir: Path | None, annotator: str | None) -> None:
    """`BadInput` when the annotator file cannot be written (read-only, immutable or full folder) or another
    annotate holds it: the writer lock is taken and given back, which creates and writes the lock file."""
    import getpass
    import os

    from lpmtool.annotate_core.session import _default_annotator
    from lpmtool.corpus.store import AnnotatorLog, unwritable_message
    from lpmtool.paths import corpus_dir as default_corpus_dir

    path = corpus_dir or default_corpus_dir()
    if not (path / "instructions.jsonl").exists():
        return  # open_session says what is wrong
    log = AnnotatorLog(path, annotator or _default_annotator(getpass))
    try:
        log.lock.acquire()
        if log.path.exists():  # (repairs wait for the TUI, which shows what they moved)
            os.close(os.open(log.path, os.O_WRONLY | os.O_APPEND))
    except OSError as exc:
        log.lock.release()
        from lpmtool.errors import BadInput

        raise BadInput(unwritable_message(log.path, exc)) from None
    log.lock.release()


def agree(
    corpus_dir: Path | None = typer.Argument(None, help="Corpus directory (default: the project's corpus/)."),
    annotators: str | None = typer.Option(None, "--annotators", help="Comma-separated names (default: all files)."),
    with_gold: bool = typer.Option(False, "--with-gold", help="Count the rule-based annotator (gold) as a coder."),
    disagreements: int = typer.Option(20, "--disagreements", "-d", min=0,
                                      help="How many disagreements to list in the text output."),
    as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
) -> None:
    """Agreement between annotators per symbol family: Cohen's kappa per pair and Krippendorff's alpha over the
    binary decisions (instruction, space, node, symbol), and the disagreements (the TUI's filter shows them)."""
    from lpmtool.annotate_core.agreement import compute_agreement, corpus_node_maps
    from lpmtool.errors import BadInput
    from lpmtool.paths import corpus_dir as default_corpus_dir

    path = corpus_dir or default_corpus_dir()
    if not path.is_dir():
        raise BadInput(f"{path}: no such corpus directory")
    names = [n.strip() for n in annotators.split(",") if n.strip()] if annotators else None
    if names is not None:
        from lpmtool.corpus.store import list_annotators
        from lpmtool.errors import did_you_mean

        known = list_annotators(path)
        unknown = [n for n in names if n not in known]
        if unknown:
            raise BadInput(f"--annotators: no annotator file for {', '.join(repr(n) for n in unknown)} in "
                           f"{path}/annotators{did_you_mean(unknown[0], known)} (known: {', '.join(known) or 'none'})")
    maps = corpus_node_maps(path, names, include_gold=with_gold)
    if len(maps) < 2:
        hint = "" if with_gold else "; add --with-gold to compare with the rule-based annotator"
        raise BadInput(f"{path}: agreement needs at least two coders, found {len(maps)} "
                       f"({', '.join(maps) or 'no annotator files'}){hint}")
    result = compute_agreement(maps)
    if as_json:
        emit_json(result.to_dict())
        return
    typer.echo(f"coders: {', '.join(result.coders)}; (instruction, space) pairs coded by two or more: "
               f"{result.shared}")
    typer.echo(f"{'space':<11}{'family':<12}{'items':>7}{'pos':>6}{'alpha':>8}{'kappa':>8}")
    for fam in result.spaces + result.families:
        typer.echo(f"{fam.space:<11}{fam.family:<12}{fam.items:>7}{fam.positives:>6}{_fmt(fam.alpha):>8}"
                   f"{_fmt(fam.mean_kappa):>8}")
    if len(result.coders) > 2:
        for fam in result.spaces:
            for (a, b), k in fam.kappa.items():
                typer.echo(f"kappa {fam.space} {a}–{b}: {_fmt(k)}")
    n = len(result.disagreements)
    typer.echo(f"{n} disagreement(s) in {len(result.disagreeing_instructions())} instruction(s)")
    for d in result.disagreements[:disagreements]:
        typer.echo(f"  {d.instruction} {d.space} {d.node} {d.symbol}: yes {','.join(d.chosen_by)} / "
                   f"no {','.join(d.not_chosen_by)}")
    if n > disagreements:
        typer.echo(f"  ... {n - disagreements} more (--disagreements N, or --json)")


def _fmt(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.3f}"
