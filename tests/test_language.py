from __future__ import annotations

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
