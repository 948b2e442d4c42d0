"""`lpmtool grammar stats|generate` and `lpmtool parse`."""

from __future__ import annotations

import typer

from lpmtool.commands._output import JSON_HELP, emit_json


def register(app: typer.Typer) -> None:
    grammar_app = typer.Typer(help="Inspect the grammars: paper (the appendix: 23 rules, 56 words) and extended.",
                              no_args_is_help=True)

    @grammar_app.command("stats")
    def stats(as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
              grammar: str = typer.Option("paper", "--grammar", help="paper (the appendix) or extended.")) -> None:
        """Counts of the grammar: phrase rules, lexicon words, nonterminals, preterminals."""
        from lpmtool.language import grammar as named_grammar

        g = named_grammar(grammar)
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
        grammar: str = typer.Option("paper", "--grammar", help="paper (the appendix) or extended."),
        as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
    ) -> None:
        """Sample N distinct sentences from the grammar (sampled top-down: the grammar has ~10^8 sentences).

        The grammar over-generates (it is a phrase-structure grammar without semantics); the corpus builder
        uses it with the scene to produce meaningful instructions.
        """
        from lpmtool.language import grammar as named_grammar

        sentences = named_grammar(grammar).generate(n, seed=seed)
        if as_json:
            emit_json({"seed": seed, "sentences": sentences})
        else:
            typer.echo("\n".join(sentences))

    grammar_app.command("parse", hidden=True)(_parse_command)
    app.add_typer(grammar_app, name="grammar")
    app.command("parse")(_parse_command)


def _parse_command(
    text: str = typer.Argument(..., help='The instruction, e.g. "pick up the leftmost blue gear".'),
    grammar: str = typer.Option("extended", "--grammar", help="extended (what a person types, rewritten into the "
                                "paper's words) or paper (the appendix)."),
    as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
) -> None:
    """Parse an instruction with the grammar and print its tree (JSON: the phrase tree with node addresses).

    Text is lower-cased, punctuation dropped and whitespace collapsed before parsing. With the extended grammar
    the tree printed is the one the models read: synonyms in the paper's words, "the" where it was left out,
    a pronoun replaced by the phrase it refers to, an ordinal or a relational superlative as the NP it chooses
    from (its choice listed under "selections").
    """
    from dataclasses import asdict

    from lpmtool.language import normalize, parse_canonical

    canonical = parse_canonical(text, grammar)
    tree = canonical.tree
    selections = {a: asdict(s) for a, s in canonical.selections.items()}
    if as_json:
        emit_json({"text": normalize(text, grammar), "grammar": grammar, "tree": str(tree).replace("\n", " "),
                   "bracketed": tree.pformat(margin=10**9),
                   "phrases": canonical.phrases().to_dict(), "selections": selections})
    else:
        typer.echo(tree.pformat(margin=100))
        for address, s in canonical.selections.items():
            how = (f"the {s.index}{_ORDINAL_SUFFIX.get(s.index, 'th')} from the {s.side}" if s.kind == "ordinal"
                   else f"the one of {s.inner} {s.kind} to {s.landmark}")
            typer.echo(f"{address}: {s.text!r} is {how}")


_ORDINAL_SUFFIX = {1: "st", 2: "nd", 3: "rd"}
