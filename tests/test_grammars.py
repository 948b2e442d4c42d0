"""The two named grammars: `paper` (the appendix) and `extended` (a superset rewritten into the paper's words)."""

from __future__ import annotations

import json

import pytest

from lpmtool.errors import BadInput
from lpmtool.language import grammar, parse, parse_canonical
from lpmtool.paths import project_root


def flat(t) -> str:
    return " ".join(str(t).split())


def _corpus():
    path = project_root() / "corpus" / "instructions.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def test_paper_grammar_keeps_the_corpus_trees():
    recs = _corpus()
    assert len(recs) == 100
    for rec in recs:
        assert flat(parse(rec["text"], "paper")) == rec["tree"], rec["id"]


def test_extended_grammar_gives_the_corpus_its_paper_trees():
    # a superset: each paper sentence parses, and to the same tree (no new rule wins a paper sentence)
    for rec in _corpus():
        assert flat(parse(rec["text"], "extended")) == rec["tree"], rec["id"]


def test_extended_is_a_superset_of_paper():
    paper, ext = grammar("paper"), grammar("extended")
    assert {str(p) for p in paper.cfg.productions()} <= {str(p) for p in ext.cfg.productions()}
    assert (paper.stats()["rules"], paper.stats()["words"]) == (23, 56)
    assert ext.stats()["rules"] > 23 and ext.stats()["words"] > 56


def test_unknown_grammar_name_is_bad_input():
    with pytest.raises(BadInput, match="unknown grammar 'fancy'"):
        grammar("fancy")


REWRITES = {
    # synonyms of pick up / put, of the relations, of "object"; a missing determiner read as "the"
    "grab the cup": "pick up the cup",
    "take the red cube": "pick up the red cube",
    "lift the leftmost blue gear": "pick up the leftmost blue gear",
    "get the ball": "pick up the ball",
    "pick up cup": "pick up the cup",
    "pick up red cube near ball": "pick up the red cube near the ball",
    "place the cube next to the ball": "put the cube near the ball",
    "move the cube beside the ball": "put the cube near the ball",
    "set the cube by the ball": "put the cube near the ball",
    "drop the cube close to the ball": "put the cube near the ball",
    "put the cube on top of the crackers box": "put the cube on the crackers box",
    "put the cube onto the crackers box": "put the cube on the crackers box",
    "put the ball into the white cup": "put the ball in the white cup",
    "put the ball inside the white cup": "put the ball in the white cup",
    "pick up the red one": "pick up the red object",
    "pick up the green thing": "pick up the green object",
    "pick up all the items": "pick up all the objects",
    "pick up the gears": "pick up the gears",
    # a name a person gives an object, read as the catalogue's; the catalogue's own name stays
    "pick up the bleach bottle": "pick up the bleach cleanser",
    "grab the white bleach bottle": "pick up the white bleach cleanser",
    "put the mustard bottle near the chef can": "put the mustard sauce bottle near the master chef can",
    "pick up the mustard sauce bottle": "pick up the mustard sauce bottle",
    "pick up the cracker box": "pick up the crackers box",
    "pick up the sugar box on your left": "pick up the sugar packet on your left",
    # a side before a singular noun picks the one furthest that way; "on the left" and "the left" stay regions
    "pick up the left cup": "pick up the leftmost cup",
    "put the right one near the left cup": "put the rightmost object near the leftmost cup",
    "pick up the left bleach bottle": "pick up the left bleach bottle",
    "pick up the cube on the left": "pick up the cube on the left",
    "put the cube in the left": "put the cube in the left",
}


@pytest.mark.parametrize("said", list(REWRITES))
def test_extended_constructions_read_in_the_papers_words(said):
    tree = parse(said, "extended")
    assert " ".join(tree.leaves()) == REWRITES[said]
    # the rewritten sentence, when it is in the paper's words, has the paper's own tree
    if all(w in grammar("paper").lexicon for w in tree.leaves()):
        assert flat(tree) == flat(parse(REWRITES[said], "paper"))


def test_extended_words_are_refused_by_the_paper_grammar():
    with pytest.raises(BadInput, match="unknown word 'grab'"):
        parse("grab the cup", "paper")
    with pytest.raises(BadInput, match="ungrammatical"):
        parse("pick up cup", "paper")


def test_plurals_of_every_noun_parse_as_plurals():
    for noun in ("gears", "blocks", "boxes", "cans", "bottles", "packets", "cylinders", "things", "items"):
        tree = parse(f"pick up all the red {noun}", "extended")
        assert [t for _, t in tree.pos()][-1] == "NNS", noun
    assert flat(parse("pick up the soccer balls", "extended")).endswith("(NP (DT the) (NN soccer) (NNS balls))))")


def test_pronoun_within_an_instruction_copies_its_antecedent():
    c = parse_canonical("pick up the green cube on your right and put it near the soccer ball", "extended")
    assert " ".join(c.tree.leaves()) == ("pick up the green cube on your right and put the green cube on your right "
                                         "near the soccer ball")
    assert c.links == {"/0/2/1": "/0/0/2"}
    them = parse_canonical("pick up all the red cubes and put them on the crackers box", "extended")
    assert " ".join(them.tree.leaves()) == "pick up all the red cubes and put all the red cubes on the crackers box"


def test_pronoun_without_antecedent_is_bad_input_or_takes_the_one_given():
    with pytest.raises(BadInput, match="'it' refers to nothing said before it"):
        parse("put it near the ball", "extended")
    before = parse("pick up the white cup", "extended")[0][2]
    c = parse_canonical("put it in the orange cup", "extended", antecedent=before)
    assert " ".join(c.tree.leaves()) == "put the white cup in the orange cup"
    assert c.links == {"/0/1": None}


def test_multiword_relations_are_one_token_and_unknown_words_keep_the_message():
    from lpmtool.language import tokenize

    g = grammar("extended")
    assert tokenize("put the cube on top of the box", g.lexicon, g.multiword)[3] == "on top of"
    with pytest.raises(BadInput, match=r"unknown word 'grabb'; did you mean 'grab'"):
        parse("grabb the cup", "extended")


def test_extended_grammar_gives_sampled_paper_sentences_their_paper_trees():
    from lpmtool.language import parse_tokens

    for text in grammar("paper").generate(300, seed=3, max_depth=8):
        tokens = text.split()
        try:
            paper_tree = parse_tokens(tokens, "paper")
        except BadInput:  # too long for the parser's bounds: the same refusal in both
            with pytest.raises(BadInput):
                parse_tokens(tokens, "extended")
            continue
        assert flat(parse_tokens(tokens, "extended")) == flat(paper_tree), text
