from __future__ import annotations

import json
import subprocess
import sys

import nltk
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lpmtool.cli import main
from lpmtool.errors import BadInput
from lpmtool.language import default_grammar, normalize, parse, parse_phrases
from lpmtool.paths import project_root

PAPER_EXAMPLES = {
    "pick up the leftmost blue gear": "(S (VP (VB pick) (PRT (RP up)) (NP (DT the) (JJS leftmost) (JJ blue) (NN gear))))",
    "pick up the largest red object": "(S (VP (VB pick) (PRT (RP up)) (NP (DT the) (JJS largest) (JJ red) (NN object))))",
    "pick up the green cup": "(S (VP (VB pick) (PRT (RP up)) (NP (DT the) (JJ green) (NN cup))))",
    "pick up the biggest blue object": "(S (VP (VB pick) (PRT (RP up)) (NP (DT the) (JJS biggest) (JJ blue) (NN object))))",
    "pick up the leftmost red block": "(S (VP (VB pick) (PRT (RP up)) (NP (DT the) (JJS leftmost) (JJ red) (NN block))))",
    "pick up the ball": "(S (VP (VB pick) (PRT (RP up)) (NP (DT the) (NN ball))))",
    "pick up the blue cube and put the blue cube near the crackers box":
        "(S (VP (VP (VB pick) (PRT (RP up)) (NP (DT the) (JJ blue) (NN cube))) (CC and)"
        " (VP (VB put) (NP (DT the) (JJ blue) (NN cube)) (PP (IN near) (NP (DT the) (NN crackers) (NN box))))))",
}


def flat(t: nltk.Tree) -> str:
    return " ".join(str(t).split())


def test_counts_match_the_paper():
    s = default_grammar().stats()
    assert (s["rules"], s["words"]) == (23, 56)


def test_grammars_folder_is_the_packaged_grammar():
    root = project_root()
    assert (root / "grammars" / "lpm.cfg").read_text() == (root / "lpmtool" / "data" / "grammar.cfg").read_text()


def test_every_label_and_colour_can_be_said():
    from lpmtool.symbols.vocabulary import COLORS, LABELS

    words = set(default_grammar().words)
    for label in LABELS:
        assert set(label.split("_")) <= words, label
    assert set(COLORS) <= words


@pytest.mark.parametrize("text", list(PAPER_EXAMPLES))
def test_paper_examples_parse_to_expected_structure(text):
    assert flat(parse(text)) == PAPER_EXAMPLES[text]


def test_phrase_tree_addresses_and_words():
    root = parse_phrases("pick up the blue cube and put the blue cube near the crackers box")
    assert root.address == "/" and root.type == "S"
    assert [p.address for p in root.walk()] == ["/", "/0", "/0/0", "/0/0/1", "/0/0/2", "/0/2", "/0/2/1",
                                                 "/0/2/2", "/0/2/2/1"]
    near = root.find("/0/2/2")
    assert near.type == "PP" and near.words == [("near", "IN")]
    assert near.text == "near the crackers box"
    assert [p.address for p in root.bottom_up()][-1] == "/"


def test_normalisation():
    assert normalize("  Pick UP the   Ball!  ") == "pick up the ball"
    assert flat(parse("Pick up the ball.")) == PAPER_EXAMPLES["pick up the ball"]


@pytest.mark.parametrize("text,needle", [("pick up the purple ball", "unknown word 'purple'"),
                                         ("", "empty instruction"), ("  ...  ", "empty instruction"),
                                         ("the ball pick up", "ungrammatical")])
def test_bad_input(text, needle):
    with pytest.raises(BadInput, match=needle):
        parse(text)


def test_generation_is_deterministic_and_parses():
    g = default_grammar()
    a = g.generate(30, seed=7)
    assert a == g.generate(30, seed=7) and len(a) == 30 and a != g.generate(30, seed=8)
    for s in a:
        parse(s)


@settings(max_examples=150, deadline=None)
@given(st.text(max_size=40) | st.lists(st.sampled_from(default_grammar().words + ["zz"]), max_size=8).map(" ".join))
def test_parser_raises_only_documented_errors(text):
    try:
        parse(text)
    except BadInput:
        pass


def test_cli_exit_codes(capsys):
    assert main(["parse", "pick up the purple ball"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "did you mean" in err
    assert main(["grammar", "stats", "--json"]) == 0
    assert '"rules": 23' in capsys.readouterr().out


def test_console_script_entry_point():
    r = subprocess.run([sys.executable, "-m", "lpmtool.cli", "parse", "the ball pick up"], capture_output=True, text=True)
    assert r.returncode == 2 and "ungrammatical" in r.stderr and "Traceback" not in r.stderr


def test_cli_usage_errors_exit_2_without_traceback(capsys):
    assert main(["grammar", "generate", "-n", "0"]) == 2
    assert main(["parse"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "Missing argument" in err


# -- the parse a person means (coordination binds looser than a relative clause) ---------------------------

def _commands(tree) -> list[str]:
    """The command VPs joined by the top-level coordinations, as text."""
    vp = tree[0]
    out = []
    while vp.label() == "VP" and len(vp) == 3 and vp[1].label() == "CC":
        out.insert(0, " ".join(vp[2].leaves()))
        vp = vp[0]
    return [" ".join(vp.leaves()), *out]


@pytest.mark.parametrize("text, commands", [
    ("pick up the gear that is on your left and put the gear in the cup",
     ["pick up the gear that is on your left", "put the gear in the cup"]),
    ("pick up the cube that is near the ball and pick up the cup",
     ["pick up the cube that is near the ball", "pick up the cup"]),
    ("pick up the ball and put the cube that is near the cup on the box and pick up the gear",
     ["pick up the ball", "put the cube that is near the cup on the box", "pick up the gear"]),
])
def test_commands_are_coordinated_above_relative_clauses(text, commands):
    assert _commands(parse(text)) == commands


def test_and_inside_a_relative_clause_stays_there():
    tree = parse("pick up the cube that is near the ball and is on your left")
    assert _commands(tree) == ["pick up the cube that is near the ball and is on your left"]
    sbar = next(t for t in tree.subtrees() if t.label() == "SBAR")
    assert "and" in sbar.leaves()


def test_every_committed_instruction_parses_to_its_stored_tree():
    from lpmtool.corpus import load_corpus

    for ins in load_corpus().instructions:
        assert " ".join(str(parse(ins.text)).split()) == " ".join(str(ins.tree).split()), ins.id


def test_long_inputs_are_one_line_errors_not_timeouts():
    fifteen = " and ".join(["pick up the red cube that is near the ball"] * 15)
    assert len(_commands(parse(fifteen))) == 15
    with pytest.raises(BadInput, match="too long: 604 words") as e:
        parse("pick up " + " ".join(["the ball near"] * 200) + " the ball")
    assert len(str(e.value)) < 200
    with pytest.raises(BadInput, match="one command is too long"):
        parse("pick up " + " ".join(["the ball near"] * 12) + " the ball")


def test_parse_json_prints_the_tree(capsys):
    from lpmtool.cli import main

    assert main(["parse", "pick up the ball", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["bracketed"] == "(S (VP (VB pick) (PRT (RP up)) (NP (DT the) (NN ball))))"


def test_relative_clause_wrappers_are_the_sbar_its_s_and_the_is_vp():
    from lpmtool.language import is_relative_wrapper

    phrases = parse_phrases("pick up the cube that is on your left and put the cube near the ball")
    wrappers = sorted((p.type, p.text) for p in phrases.walk() if is_relative_wrapper(p))
    assert wrappers == [("S", "is on your left"), ("SBAR", "that is on your left"), ("VP", "is on your left")]


@pytest.mark.parametrize("text, destination", [
    ("put the white gear in the yellow cup on your left", "(NP (NP (DT the) (JJ yellow) (NN cup)) (PP (IN on) (NP (PRP your) (NN left))))"),
    ("put the red cube near the ball on the right", "(NP (NP (DT the) (NN ball)) (PP (IN on) (NP (DT the) (NN right))))"),
])
def test_a_put_goes_to_an_object_not_to_a_region(text, destination):
    """Two parses of equal size: the region attaches to the landmark, the verb's PP names an object (rule 3)."""
    vp = parse(text)[0]
    assert [c.label() for c in vp] == ["VB", "NP", "PP"]
    assert " ".join(str(vp[2][1]).split()) == destination
