"""`lpmtool grammar stats|generate` and `lpmtool parse`."""

from __future__ import annotations

import typer

from lpmtool.commands._output import JSON_HELP, emit_json


def register(app: typer.Typer) -> None:
    grammar_app = typer.Typer(help="Inspect the appendix grammar (23 rules, 56 words).", no_args_is_help=True)

    @grammar_app.command("stats")
    def stats(as_json: bool = typer.Option(False, "--json", help=JSON_HELP)) -> None:
        """Counts of the grammar: phrase rules, lexicon words, nonterminals, preterminals."""
        from lpmtool.language import default_grammar

        g = default_grammar()
        s = g.stats()
        if as_json:
            emit_json({**s, "words_by_tag": g.words_by_tag, "rule_list": [str(p) for p in g.phrase_rules]})
            return
        typer.echo(f"rules         {s['rules']}\nwords         {s['words']}\n"
                   f"nonterminals  {s['nonterminals']} ({', '.join(g.nonterminals)})\n"
                   f"preterminals  {s['preterminals']} ({', '.join(g.preterminals)})\nstart         {s['start']}")

    @grammar_app.command("generate")
    def generate(
        n: int = typer.Option(10, "-n", "--number", min=1, help="How many distinct sentences."),
        seed: int = typer.Option(0, "--seed", help="Random seed; the same seed gives the same sentences."),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Sample N distinct sentences from the grammar (sampled top-down: the grammar has ~10^8 sentences).

        The grammar over-generates (it is a phrase-structure grammar without semantics); the corpus builder
        uses it with the scene to produce meaningful instructions.
        """
        from lpmtool.language import default_grammar

        sentences = default_grammar().generate(n, seed=seed)
        if as_json:
            emit_json({"seed": seed, "sentences": sentences})
        else:
            typer.echo("\n".join(sentences))

    grammar_app.command("parse", hidden=True)(_parse_command)
    app.add_typer(grammar_app, name="grammar")
    app.command("parse")(_parse_command)


def _parse_command(
    text: str = typer.Argument(..., help='The instruction, e.g. "pick up the leftmost blue gear".'),
    as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
) -> None:
    """Parse an instruction with the grammar and print its tree (JSON: the phrase tree with node addresses).

    Text is lower-cased, punctuation dropped and whitespace collapsed before parsing.
    """
    from lpmtool.language import normalize, parse, phrase_tree

    tree = parse(text)
    if as_json:
        emit_json({"text": normalize(text), "tree": str(tree).replace("\n", " "),
                   "bracketed": tree.pformat(margin=10**9),
                   "phrases": phrase_tree(tree).to_dict()})
    else:
        typer.echo(tree.pformat(margin=100))
