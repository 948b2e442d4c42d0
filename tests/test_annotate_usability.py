"""What an annotator meets in the first minutes: the symbol filter's highlight, Escape typed quickly before a key,
the terminal's size (snapshots at 100×30 and 160×48, a message at 80×24), every object in the table, choosing
objects in the table, clearing a whole instruction, copying child symbols up."""

from __future__ import annotations

import pytest
from annotate_support import make_corpus, scenes

from lpmtool.annotate import create_app
from lpmtool.annotate.widgets import ObjectTable, SymbolFilter, SymbolList
from lpmtool.annotate_core.scene import SceneObject, StaticScenes

SIZE = (120, 36)


@pytest.fixture
def corpus(tmp_path, monkeypatch):
    made = make_corpus(tmp_path)
    monkeypatch.chdir(tmp_path)  # the title and the status line show "corpus/...": the same in every run
    return made.relative_to(tmp_path)


def _app(corpus, scene_source=None, **kw):
    src = scene_source or scenes(corpus)
    return create_app(corpus, "alice", scenes=src, scene_objects=src.scene_objects, **kw)


def _twenty_objects(corpus) -> StaticScenes:
    """fx01 with 15 more objects than the fixture (o6..o20), as the shipped scenes have."""
    base = scenes(corpus)
    objs = dict(base._objects)
    objs["fx01"] = objs["fx01"] + [SceneObject(f"o{k}", "cube", "green", "cuboid", "left", (0.01 * k, 0.0, 0.02))
                                   for k in range(6, 21)]
    return StaticScenes(objs, base._images)


@pytest.mark.asyncio
async def test_exact_match_first_and_the_highlight_follows_the_retyped_filter(corpus):
    app = _app(corpus)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("t", "slash", *"relation:nearest")
        lst = app.query_one("#symbols", SymbolList)
        assert lst.highlighted_symbol() == "relation:nearest"
        await pilot.press("backspace", "backspace", "backspace")  # "relation:near": the exact match, not nearest
        assert lst.names[0] == "relation:near" and lst.highlighted_symbol() == "relation:near"
        await pilot.press("down")
        assert lst.highlighted_symbol() == "relation:nearest"
        await pilot.press("backspace", "r")  # retyped: the highlight goes back to the first match
        assert lst.highlighted_symbol() == "relation:near"
        await pilot.press("enter")
        assert "relation:near" in app.session.symbols(app.iid, "task", "/")
        await pilot.press("escape", "q")


@pytest.mark.asyncio
async def test_escape_typed_quickly_before_a_key_does_not_lose_the_key(corpus):
    from textual._xterm_parser import XTermParser

    # what a terminal sends for Esc then t within Textual's ESCDELAY: one escape sequence, read as alt+t
    parser = XTermParser()
    list(parser.feed("\x1bt"))
    import time

    time.sleep(0.15)
    assert [e.key for e in parser.tick()] == ["alt+t"]
    app = _app(corpus)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("slash", *"cd:blue")
        assert isinstance(app.focused, SymbolFilter)
        await pilot.press("alt+t")  # = Escape (back to the list), then t (switch tab)
        assert isinstance(app.focused, SymbolList) and app.space == "task"
        assert app.query_one("#symfilter", SymbolFilter).value == "cd:blue"
        await pilot.press("q")


@pytest.mark.asyncio
async def test_80x24_says_how_big_the_terminal_must_be(corpus):
    app = _app(corpus)
    async with app.run_test(size=(80, 24)) as pilot:
        message = str(app.query_one("#too-small").render())
        assert "at least 100×30" in message and "80×24" in message
        assert app.query_one("#too-small").display and not app.query_one("#main").display
        await pilot.press("x")  # keys do nothing that cannot be seen
        assert not app.session.touched(app.iid)
        await pilot.press("q")
    assert app.return_code == 0


@pytest.mark.parametrize("size", [(100, 30), (160, 48)])
def test_snapshot(corpus, snap_compare, size):
    async def settle(pilot):
        await pilot.app.workers.wait_for_complete()
        await pilot.pause()

    assert snap_compare(_app(corpus), terminal_size=size, run_before=settle)


@pytest.mark.parametrize("size", [(100, 30), (160, 48)])
@pytest.mark.asyncio
async def test_footer_shows_help_and_quit_and_the_list_grows_with_the_width(corpus, size):
    app = _app(corpus)
    async with app.run_test(size=size) as pilot:
        footer = ""
        for _ in range(100):  # the Footer fills in after its first paint: later still on a loaded machine
            await pilot.pause(0.02)
            footer = "".join(seg.text for seg in app.screen._compositor.render_strips()[-1])
            if footer.strip():
                break
        assert footer.lstrip().startswith("? Help  q Quit")
        width = app.query_one("#left").outer_size.width
        assert width == (30 if size[0] == 100 else 35)
        await pilot.press("q")


@pytest.mark.asyncio
async def test_every_object_is_in_the_table_and_objects_are_chosen_there(corpus):
    src = _twenty_objects(corpus)
    app = _app(corpus, src)
    async with app.run_test(size=(160, 48)) as pilot:
        await app.workers.wait_for_complete()
        await pilot.pause()
        table = app.query_one("#objects", ObjectTable)
        assert table.row_count == 20 and table.size.height >= 21  # header + 20 rows, no scrolling needed
        await pilot.press("j", "j", "j", "o")  # /0/2; the table takes the focus, Γ^S tab
        assert app.focused is table and app.space == "task"
        await pilot.press("down", "space", *["down"] * 10, "enter", "escape")  # o2 and o12
        assert app.session.symbols(app.iid, "task", "/0/2")[-2:] == ("object:o2", "object:o12")
        assert isinstance(app.focused, SymbolList)
        await pilot.press("q")
    app = _app(corpus, src)
    async with app.run_test(size=(100, 30)) as pilot:  # a small terminal: the table scrolls to the cursor
        await app.workers.wait_for_complete()
        await pilot.pause()
        await pilot.press("o", *["down"] * 19)
        table = app.query_one("#objects", ObjectTable)
        assert table.cursor_row == 19 and table.scroll_offset.y > 0
        await pilot.press("escape", "q")


@pytest.mark.asyncio
async def test_clear_all_and_copy_up(corpus):
    app = _app(corpus)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("X")
        s = app.session
        assert all(not s.symbols("fx01-01", sp, a) for sp in ("perceptual", "task") for a in s.addresses("fx01-01"))
        await pilot.press("j", "j", "j", "slash", *"cd:blue", "enter", "escape")  # /0/2
        await pilot.press("k", "k", "c")  # /0 gets what its children hold
        assert s.symbols("fx01-01", "perceptual", "/0") == ("cd:blue",)
        await pilot.press("z", "z")  # one undo each: copy-up, toggle; then the whole clear
        await pilot.press("z")
        assert s.symbols("fx01-01", "perceptual", "/") == ("gd:cuboid|cd:blue", "pd:6dof|cd:blue")
        await pilot.press("q")


@pytest.mark.asyncio
async def test_the_footer_is_recomputed_on_every_resize(corpus):
    """160×48 → 100×30 → 160×48 used to leave the footer as it was at 100 columns."""
    app = _app(corpus)

    def footer() -> str:
        return "".join(seg.text for seg in app.screen._compositor.render_strips()[-1]).rstrip()

    async with app.run_test(size=(160, 48)) as pilot:
        await pilot.pause()
        wide = footer()
        await pilot.resize_terminal(100, 30)
        await pilot.pause()
        narrow = footer()
        await pilot.resize_terminal(160, 48)
        await pilot.pause()
        assert footer() == wide and len(wide) > 120 >= 100 >= len(narrow)
        assert narrow.startswith(" ? Help  q Quit") and wide.startswith(narrow)
        await pilot.press("q")


@pytest.mark.asyncio
async def test_help_counts_the_symbols_the_list_holds(corpus):
    from lpmtool.symbols import symbol_names

    app = _app(corpus)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("f1")
        notes = str(app.screen.query_one("#help-notes").render())
        assert f"the {len(symbol_names())} perceptual symbols" in notes and len(symbol_names()) == 160
        await pilot.press("escape", "q")
