"""The annotation screen a newcomer can read (issue 30.7) and its smaller rooms (issue 28.5): titled panes with a
visible focus and the Tab order in the footer, the suggestion as a difference accepted or rejected symbol by
symbol, the node's symbols first, the tree's counts explained, a status line about the instruction shown; no
module of the app over 400 lines and no function over 80."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from annotate_support import latest, make_corpus, scenes

from lpmtool.annotate import create_app
from lpmtool.annotate.panes import InstructionsPane, ScenePane, SuggestionPane, SymbolsPane, TreePane
from lpmtool.annotate.widgets import ObjectTable, SymbolList
from lpmtool.annotate_core import open_session
from lpmtool.annotate_core.review import Difference, SuggestionReview
from lpmtool.errors import BadInput

SIZE = (120, 36)
APP_DIR = Path(__file__).resolve().parents[1] / "lpmtool" / "annotate"


@pytest.fixture
def corpus(tmp_path):
    return make_corpus(tmp_path)


def _app(corpus):
    src = scenes(corpus)
    return create_app(corpus, "alice", scenes=src, scene_objects=src.scene_objects)


def _footer(app) -> str:
    return "".join(seg.text for seg in app.screen._compositor.render_strips()[-1])


def _status(app) -> str:
    return str(app.query_one("#status").render())


@pytest.mark.asyncio
async def test_titled_panes_a_visible_focus_and_the_tab_order_in_the_footer(corpus):
    app = _app(corpus)
    async with app.run_test(size=SIZE) as pilot:
        await app.workers.wait_for_complete()
        await pilot.pause()
        panes = app.panes()
        assert [p.label for p in panes] == ["1 Instructions", "2 Tree", "3 Suggestion", "4 Symbols", "5 Scene"]
        assert all(str(p.border_title).strip().startswith(p.label) for p in panes)
        visits = []
        for _ in range(5):  # from the symbol list (4) round the five panes
            pane = app.focused_pane()
            lit = [p for p in panes if p.has_focus_within]
            # the lit border and title are the focused pane's only
            assert lit == [pane] and pane.styles.border_top[1] != panes[(panes.index(pane) + 1) % 5].styles.border_top[1]
            visits.append(pane.NUMBER)
            nxt = panes[pane.NUMBER % 5]
            assert f"Tab ▸ {nxt.label}" in _footer(app)
            await pilot.press("tab")
        assert visits == [4, 5, 1, 2, 3]
        assert isinstance(app.focused, SymbolList)
        await pilot.press("shift+tab")
        assert isinstance(app.focused_pane(), SuggestionPane)
        await pilot.press("q")


@pytest.mark.asyncio
async def test_tab_into_the_scene_chooses_objects_there(corpus):
    app = _app(corpus)
    async with app.run_test(size=SIZE) as pilot:
        await app.workers.wait_for_complete()
        await pilot.pause()
        await pilot.press("j", "j", "j", "tab")  # /0/2, Symbols -> Scene
        table = app.query_one("#objects", ObjectTable)
        assert app.focused is table and table.cursor_type == "row" and app.space == "perceptual"
        await pilot.press("down", "space")  # o2 (on Γ^S, which the symbol list now shows)
        assert app.space == "task"
        assert "object:o2" in app.session.symbols("fx01-01", "task", "/0/2")
        await pilot.press("tab")  # leaving the table takes its cursor away
        assert isinstance(app.focused_pane(), InstructionsPane) and table.cursor_type == "none"
        await pilot.press("enter")  # Enter in the list: on to the tree
        assert isinstance(app.focused_pane(), TreePane)
        await pilot.press("enter")  # and from the tree to the symbols
        assert isinstance(app.focused, SymbolList)
        await pilot.press("q")


@pytest.mark.asyncio
async def test_a_suggestion_is_a_difference_accepted_or_rejected_symbol_by_symbol(corpus):
    app = _app(corpus)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("j", "x")  # /0 of fx01-01 emptied: the rules suggest its two symbols back
        diff = app.query_one(SuggestionPane).diff
        assert [str(d) for d in diff.differences] == ["+ gd:cuboid|cd:blue", "+ pd:6dof|cd:blue"]
        assert "rules" in str(app.query_one(SuggestionPane).border_title)
        await pilot.press("plus")  # the first alone
        s = app.session
        assert s.symbols("fx01-01", "perceptual", "/0") == ("gd:cuboid|cd:blue",)
        assert [str(d) for d in diff.differences] == ["+ pd:6dof|cd:blue"]
        await pilot.press("minus")  # the other rejected: the node stays without it, the difference is gone
        assert s.symbols("fx01-01", "perceptual", "/0") == ("gd:cuboid|cd:blue",)
        assert diff.differences == [] and "1 rejected" in diff.note
        assert "rejected + pd:6dof|cd:blue" in _status(app)
        await pilot.press("slash", *"rd:left", "enter", "escape")  # a symbol the rules do not suggest
        assert [str(d) for d in diff.differences] == ["− rd:left"]
        await pilot.press("tab", "tab", "tab", "tab")  # Symbols -> Scene -> List -> Tree -> Suggestion
        assert isinstance(app.focused_pane(), SuggestionPane)
        assert "Accept this" in _footer(app) and "Reject this" in _footer(app)
        await pilot.press("space")  # accepted from the pane: removed
        assert s.symbols("fx01-01", "perceptual", "/0") == ("gd:cuboid|cd:blue",)
        await pilot.press("z")  # every accepted difference is an ordinary saved edit
        assert s.symbols("fx01-01", "perceptual", "/0") == ("gd:cuboid|cd:blue", "rd:left")
        await pilot.press("q")
    assert latest(corpus, "alice")[("fx01-01", "perceptual")]["nodes"]["/0"] == ["gd:cuboid|cd:blue", "rd:left"]


def test_review_in_the_core_accepts_and_rejects_one_difference(corpus):
    s, _ = open_session(corpus, "alice", scene_objects=scenes(corpus).scene_objects)
    try:
        review = SuggestionReview(s)
        s.set_node("fx01-01", "perceptual", "/", ["pd:6dof|cd:blue", "rd:left"])
        assert review.differences("fx01-01", "perceptual", "/") == [Difference("gd:cuboid|cd:blue", True),
                                                                    Difference("rd:left", False)]
        review.accept("fx01-01", "perceptual", "/", Difference("rd:left", False))
        assert s.symbols("fx01-01", "perceptual", "/") == ("pd:6dof|cd:blue",)
        review.reject("fx01-01", "perceptual", "/", Difference("gd:cuboid|cd:blue", True))
        assert review.differences("fx01-01", "perceptual", "/") == []
        assert review.rejected("fx01-01", "perceptual", "/") == 1
        with pytest.raises(BadInput, match="not a difference"):
            review.accept("fx01-01", "perceptual", "/", Difference("cd:red", True))
    finally:
        s.log.release()


@pytest.mark.asyncio
async def test_the_nodes_symbols_come_first_and_the_counts_are_explained(corpus):
    app = _app(corpus)
    async with app.run_test(size=SIZE) as pilot:
        lst = app.query_one("#symbols", SymbolList)
        assert lst.names[:2] == ["gd:cuboid|cd:blue", "pd:6dof|cd:blue"] and lst.highlighted == 0
        assert sorted(lst.names[2:]) == sorted(set(lst.names) - {"gd:cuboid|cd:blue", "pd:6dof|cd:blue"})
        assert "Γ^P · ticked on top" in str(app.query_one(SymbolsPane).border_title)
        await pilot.press("j", "j")  # /0/1 holds nothing: the space in its order
        assert lst.names[:3] == ["cd:red", "cd:green", "cd:blue"]
        await pilot.press("down", "down", "space")  # cd:blue ticked: it moves up, the highlight with it
        assert lst.names[0] == "cd:blue" and lst.highlighted_symbol() == "cd:blue"
        assert "P3 S2 = 3 Γ^P + 2 Γ^S symbols on the node" in str(app.query_one(TreePane).border_subtitle)
        await pilot.press("q")


@pytest.mark.asyncio
async def test_the_status_line_speaks_of_the_instruction_shown(corpus):
    app = _app(corpus)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("x")
        assert "fx01-01: cleared / (perceptual)" in _status(app)
        await pilot.press("n")
        status = _status(app)
        assert "fx01-02:" in status and "cleared" not in status and "not edited yet" in status
        await pilot.press("p")
        assert "fx01-01:" in _status(app) and "edited, not reviewed" in _status(app)
        assert isinstance(app.query_one(ScenePane), ScenePane)
        await pilot.press("q")


def _long_functions(tree: ast.AST) -> list[tuple[str, int]]:
    return [(node.name, node.end_lineno - node.lineno + 1) for node in ast.walk(tree)
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno >= 80]


def test_the_app_is_split_into_small_modules():
    sizes = {p.relative_to(APP_DIR).as_posix(): len(p.read_text().splitlines()) for p in APP_DIR.rglob("*.py")}
    assert {"panes/instructions.py", "panes/tree.py", "panes/suggestion.py", "panes/symbols.py",
            "panes/scene.py"} <= set(sizes)
    assert {name: n for name, n in sizes.items() if n > 400} == {}
    long = {p.name: _long_functions(ast.parse(p.read_text())) for p in APP_DIR.rglob("*.py")}
    assert {name: f for name, f in long.items() if f} == {}


def test_the_task_list_offers_places_at_a_region_after_the_sgs_space():
    from lpmtool.symbols import parse_task_symbol, task_space

    pane = SymbolsPane()
    assert pane.set_task_space("s", ["o10", "o2"])
    names = pane.spaces["task"]
    assert names[:len(task_space(["o2", "o10"]))] == task_space(["o2", "o10"])  # the SG's space unchanged, first
    extra = names[len(task_space(["o2", "o10"])):]
    assert "constraint:place(o2,in,region:center)" in extra and "constraint:place(o10,on,region:left)" in extra
    assert len(extra) == 2 * 2 * 3 and all(parse_task_symbol(n).value == "place" for n in extra)
