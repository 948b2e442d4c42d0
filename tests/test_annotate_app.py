"""The annotation TUI driven by keys (Textual's Pilot, no terminal)."""

from __future__ import annotations

import json

import pytest
from annotate_support import app_kwargs, latest, make_corpus

from lpmtool.annotate import create_app
from lpmtool.annotate.screens import ErrorScreen, HelpScreen
from lpmtool.annotate.widgets import SymbolFilter, SymbolList

SIZE = (120, 36)
pytestmark = pytest.mark.asyncio


@pytest.fixture
def corpus(tmp_path):
    return make_corpus(tmp_path)


def _app(corpus, name="alice", **kw):
    return create_app(corpus, name, **app_kwargs(corpus), **kw)


def _status(app) -> str:
    return str(app.query_one("#status").render())


async def test_annotate_a_node_by_keys_quit_reopen(corpus):
    app = _app(corpus)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("n")  # fx01-02 "pick up the leftmost red gear"
        await pilot.press("j", "j", "j")  # / -> /0 -> /0/1 -> /0/2
        assert (app.iid, app.address) == ("fx01-02", "/0/2")
        await pilot.press("slash", *"cd:red", "enter", "escape")  # filter, toggle the highlighted match
        assert isinstance(app.focused, SymbolList)
        await pilot.press("t", "slash", *"pick(o5", "enter", "escape")  # Γ^S tab
        await pilot.press("r")
        assert "saved" in _status(app) and "marked fx01-02 reviewed" in _status(app)
        assert str(app.query_one("#progress").render()) == "1/6 reviewed"
        await pilot.press("q")
    assert app.return_code == 0
    saved = latest(corpus, "alice")
    assert saved[("fx01-02", "perceptual")]["nodes"]["/0/2"] == ["gd:cylinder|cd:red", "cd:red"]
    assert saved[("fx01-02", "task")]["nodes"]["/0/2"] == ["object:o2", "relation:leftmost", "constraint:pick(o5)"]
    assert saved[("fx01-02", "task")]["reviewed"] is True

    app2 = _app(corpus)
    async with app2.run_test(size=SIZE) as pilot:  # resumed where alice left: instruction, node and tab
        assert (app2.iid, app2.address, app2.space) == ("fx01-02", "/0/2", "task")
        assert "resumed at fx01-02 /0/2" in _status(app2)
        await pilot.press("t")
        assert "cd:red" in app2.query_one("#symbols", SymbolList).selected
        assert str(app2.query_one("#progress").render()) == "1/6 reviewed"
        await pilot.press("q")


async def test_undo_redo_by_keys(corpus):
    app = _app(corpus)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("j", "j", "j", "x")  # clear /0/2 of fx01-01 (Γ^P)
        lst = app.query_one("#symbols", SymbolList)
        assert lst.selected == []
        await pilot.press("k", "k", "z")  # undo from another node: back to /0/2, restored
        assert app.address == "/0/2" and lst.selected == ["gd:cuboid|cd:blue"]
        await pilot.press("y")
        assert lst.selected == []
        await pilot.press("ctrl+z")
        assert lst.selected == ["gd:cuboid|cd:blue"]
        await pilot.press("q")
    nodes = [r["nodes"]["/0/2"] for r in json.loads("[" + ",".join(
        (corpus / "annotators" / "alice.jsonl").read_text().splitlines()) + "]")]
    assert nodes == [[], ["gd:cuboid|cd:blue"], [], ["gd:cuboid|cd:blue"]]


async def test_keys_work_while_the_filter_box_has_focus(corpus):
    app = _app(corpus)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("slash")
        assert isinstance(app.focused, SymbolFilter)
        await pilot.press(*"pd:6dof|gd")  # letters type into the box ...
        assert app.query_one("#symfilter", SymbolFilter).value == "pd:6dof|gd"
        assert app.query_one("#symbols", SymbolList).names == [
            "pd:6dof|gd:sphere", "pd:6dof|gd:cylinder", "pd:6dof|gd:cuboid"]
        await pilot.press("ctrl+down", "ctrl+down", "down", "enter")  # ... aliases still act
        assert app.address == "/0/1"
        assert app.session.symbols("fx01-01", "perceptual", "/0/1") == ("pd:6dof|gd:cylinder",)
        await pilot.press("ctrl+z", "pagedown", "f5")
        assert app.iid == "fx01-02" and app.session.is_reviewed("fx01-02")
        assert app.session.symbols("fx01-01", "perceptual", "/0/1") == ()
        assert isinstance(app.focused, SymbolFilter)
        await pilot.press("f1")
        assert isinstance(app.screen, HelpScreen)
        await pilot.press("escape", "escape")
        assert isinstance(app.focused, SymbolList)
        await pilot.press("q")


async def test_instruction_filter(corpus):
    app = _app(corpus)
    async with app.run_test(size=SIZE) as pilot:
        olist = app.query_one("#instructions")
        await pilot.press("r", "n", "n", "x")  # review fx01-01; change fx01-03
        await pilot.press("f")  # not yet reviewed
        assert app.filter_id == "unreviewed" and olist.row_count == 5
        await pilot.press("f")  # changed from gold
        assert app.filter_id == "changed" and olist.row_count == 1 and app.iid == "fx01-03"
        await pilot.press("f")  # disagreements: no other annotator
        assert app.filter_id == "disagree" and olist.row_count == 0
        await pilot.press("f", "f")
        assert app.filter_id == "all" and olist.row_count == 6
        await pilot.press("u")  # next unreviewed after fx01-03
        assert app.iid == "fx02-01"
        await pilot.press("q")


async def test_help_screen_lists_every_key(corpus):
    from lpmtool.annotate.keys import KEYS

    app = _app(corpus)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("question_mark")
        assert isinstance(app.screen, HelpScreen)
        from rich.console import Console

        console = Console(width=200, record=True, file=open("/dev/null", "w"))  # noqa: SIM115
        console.print(app.screen.query_one("#help-keys").content)
        text = console.export_text()
        for k in KEYS:
            assert k.description in text
        await pilot.press("n", "x", "t")  # annotation keys do nothing under the help screen
        assert app.iid == "fx01-01" and app.space == "perceptual" and app.session.status.records_written == 0
        await pilot.press("escape")
        assert not isinstance(app.screen, HelpScreen)
        await pilot.press("f1")
        assert isinstance(app.screen, HelpScreen)
        await pilot.press("f1")
        assert not isinstance(app.screen, HelpScreen)
        ids = {b.id for b in app.BINDINGS}
        assert {f"{k.id}" for k in KEYS} <= ids and all(b.tooltip for b in app.BINDINGS)
        await pilot.press("q")


async def test_invalid_corpus_file_opens_an_error_screen(corpus):
    lines = (corpus / "gold.jsonl").read_text().splitlines()
    lines[2] = lines[2].replace("gd:cylinder|cd:red", "cd:purple", 1)
    (corpus / "gold.jsonl").write_text("\n".join(lines) + "\n")
    app = _app(corpus)
    async with app.run_test(size=SIZE) as pilot:
        assert isinstance(app.screen, ErrorScreen)
        msg = str(app.screen.query_one("#error-message").render())
        assert "gold.jsonl:3:" in msg and "cd:purple" in msg
        await pilot.press("n", "t", "slash", "f1")  # no corpus behind the error screen: nothing happens
        assert isinstance(app.screen, ErrorScreen)
        await pilot.press("q")
    assert app.return_code == 2


async def test_a_second_instance_is_refused(corpus):
    first = _app(corpus)
    async with first.run_test(size=SIZE) as pilot:
        await pilot.press("x")
        second = _app(corpus)
        async with second.run_test(size=SIZE) as pilot2:
            assert isinstance(second.screen, ErrorScreen)
            assert "open in another lpmtool annotate" in str(second.screen.query_one("#error-message").render())
            await pilot2.press("q")
        assert second.return_code == 2
        other = _app(corpus, "bob")  # another annotator's file is fine
        async with other.run_test(size=SIZE) as pilot3:
            assert not isinstance(other.screen, ErrorScreen)
            await pilot3.press("q")
        await pilot.press("q")


async def test_scene_picture_and_object_table(corpus):
    app = _app(corpus)
    async with app.run_test(size=SIZE) as pilot:
        await app.workers.wait_for_complete()
        await pilot.pause()
        table = app.query_one("#objects")
        assert table.row_count == 5
        assert "▀" in str(app.query_one("#picture").render())
        await pilot.press("t")  # Γ^S of fx01: 5 objects
        names = app.query_one("#symbols", SymbolList).names
        assert "object:o5" in names and "constraint:place(o1,in,o5)" in names and "object:o6" not in names
        await pilot.press("q")


async def test_a_burst_of_keys_into_the_filter_does_not_crash(corpus):
    """Keys that arrive together (a fast typist, a paste, tmux send-keys) reach the filter box, and the
    highlight messages queued for options the filter has just removed are dropped."""
    from textual import events

    app = _app(corpus)
    async with app.run_test(size=SIZE) as pilot:
        for key, char in [("slash", "/"), *((c if c.isalnum() else "colon", c) for c in "object:o7")]:
            app.post_message(events.Key(key, char))
        await pilot.pause(0.5)
        assert app.query_one("#symfilter", SymbolFilter).value == "object:o7"
        assert app.query_one("#symbols", SymbolList).names == []
        await pilot.press("escape", "t")
        assert app.query_one("#symbols", SymbolList).names == []  # fx01 has o1..o5 only
        await pilot.press("q")
    assert app.return_code == 0


async def test_low_confidence_filter_with_a_model(corpus):
    from types import SimpleNamespace

    from lpmtool.annotate_core.session import GoldSuggester
    from lpmtool.annotate_core.suggest import ModelSuggester

    class FakeLPM:
        def infer(self, phrases):
            nodes = {a: ["cd:green"] for a in phrases.addresses()}
            return SimpleNamespace(nodes=nodes, score=-0.01 if "ball" in phrases.text else -9.0 * len(nodes))

    app = _app(corpus, suggesters=[GoldSuggester(), ModelSuggester(FakeLPM())])
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("f", "f", "f", "f")  # all -> unreviewed -> changed -> disagree -> low confidence
        await app.workers.wait_for_complete()
        await pilot.pause()
        assert app.filter_id == "lowconf"
        assert [app.session.instructions[i].id for i in app.rows] == ["fx01-01", "fx01-02", "fx02-01", "fx02-03"]
        await pilot.press("s", "a")  # suggestions from the model; accept it for the root
        assert app.session.symbols(app.iid, "perceptual", "/") == ("cd:green",)
        await pilot.press("q")
