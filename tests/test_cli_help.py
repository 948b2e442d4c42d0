"""`--help` reads well: flags show no type (no `--quick <bool>`), and help paragraphs are re-wrapped to the
terminal instead of breaking where the docstring's source lines did."""

from __future__ import annotations

import re

import pytest

from lpmtool.cli import main, unwrap_paragraphs

COMMANDS = (["ground"], ["shell"], ["train"], ["eval"], ["perceive"], ["scenes", "show"], ["annotate"])


@pytest.mark.parametrize("command", COMMANDS, ids=" ".join)
def test_flags_show_no_type_and_paragraphs_are_whole(command, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "3000")
    assert main([*command, "--help"]) == 0
    out = capsys.readouterr().out
    assert "<bool>" not in out
    assert re.search(r"--json\s+Print", out) or command == ["annotate"]  # the flag, then straight its help
    # on a 3000-column terminal every paragraph fits one line: no line of prose ends in the middle of a sentence
    prose = [line.strip() for line in out.splitlines() if line.strip() and not line.lstrip().startswith(("│", "╭", "╰"))]
    for line in prose[1:]:
        assert line.endswith((".", ":", ")", "]", "...", "`", "'")) or line.startswith("Usage"), line


def test_unwrap_keeps_lists_and_paragraphs():
    text = "First line\n    continues here.\n\n    Second para\n    goes on.\n    - item one\n    - item two"
    assert unwrap_paragraphs(text) == "First line continues here.\n\nSecond para goes on.\n- item one\n- item two"
    assert unwrap_paragraphs(None) is None
