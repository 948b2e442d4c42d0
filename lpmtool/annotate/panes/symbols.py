"""Pane 4, the node's symbols: one type-to-filter box over two tabs (Γ^P, Γ^S) of one checkable list, the symbols
the node holds grouped first."""

from __future__ import annotations

import re
from collections.abc import Sequence

from textual import on
from textual.app import ComposeResult
from textual.message import Message
from textual.widgets import Tab, Tabs

from lpmtool.annotate.panes.base import Pane
from lpmtool.annotate.widgets import SymbolFilter, SymbolList

TAB_NAMES = {"perceptual": "Γ^P", "task": "Γ^S"}


def natural(oid: str) -> tuple:
    """``o2`` before ``o10``."""
    return tuple(int(t) if t.isdigit() else t for t in re.split(r"(\d+)", oid))


def ordered(names: Sequence[str], query: str, checked: set[str]) -> list[str]:
    """The names the filter keeps (every term of `query` must occur), best match first: the exact match
    (``relation:near`` before ``relation:nearest``), then the names that start with the query, then the rest;
    within each, the symbols the node holds first, each group in space order. Without a query: the node's
    symbols, then the rest of the space."""
    if not query:  # the common case, every node change: two passes, no sort
        return [n for n in names if n in checked] + [n for n in names if n not in checked]
    terms = query.split()

    def rank(n: str) -> tuple[int, int]:
        tail = n.split(":", 1)[-1]
        match = 0 if n == query or tail == query else (1 if n.startswith(query) or tail.startswith(query) else 2)
        return (match, 0 if n in checked else 1)

    return sorted((n for n in names if all(t in n for t in terms)), key=rank)


class SymbolsPane(Pane):
    """The symbols of the node in the tab's space. The app tells it the node (`show_node`) and the scene
    (`set_task_space`); it keeps the filter, each tab's highlight and the order, and asks the app for edits
    (`SymbolList.ToggleRequested`, bubbling) and for a tab switch (`SpaceChosen`, from a click on a tab)."""

    NUMBER, NAME = 4, "Symbols"

    class SpaceChosen(Message):
        def __init__(self, space: str) -> None:
            super().__init__()
            self.space = space

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.space = "perceptual"
        self.query_text = ""
        self.spaces: dict[str, list[str]] = {"perceptual": [], "task": []}  # every symbol of each space
        self.task_scene: str | None = None
        self.checked: set[str] = set()
        self._highlight: dict[str, str | None] = {}
        self._node: tuple[str, str] | None = None  # the (instruction, address) shown

    def compose(self) -> ComposeResult:
        yield SymbolFilter(placeholder="/ filter · Enter toggles · Esc back", id="symfilter")
        # one list under two tabs: switching swaps its rows (no relayout, no focus change)
        yield Tabs(Tab("Γ^P perceptual", id="tab-perceptual"), Tab("Γ^S task", id="tab-task"), id="tabs")
        yield SymbolList("perceptual", id="symbols")

    def on_mount(self) -> None:
        from lpmtool.symbols import symbol_names

        self.spaces["perceptual"] = list(symbol_names())
        self.query_one("#tabs", Tabs).can_focus = False

    @property
    def list(self) -> SymbolList:
        return self.query_one("#symbols", SymbolList)

    def focus_target(self) -> SymbolList:
        return self.list

    def set_task_space(self, scene: str, ids: Sequence[str] | None) -> bool:
        """The Γ^S space of `scene`'s objects (None: not known yet), with the places at a region after it (the
        extended grammar's "put the ball in the middle"); True when it changed."""
        from lpmtool.symbols import region_places, task_space

        if scene == self.task_scene and (ids is None) == (not self.spaces["task"]):
            return False
        self.task_scene = scene
        ordered_ids = sorted(ids or (), key=natural)
        self.spaces["task"] = [] if ids is None else task_space(ordered_ids) + region_places(ordered_ids)
        return True

    def show_node(self, node: tuple[str, str], space: str, checked: Sequence[str]) -> None:
        """The list of `space` for `node` (instruction, address) holding `checked`: its symbols first. Another
        node starts at the top of the list (its symbols in sight; with a filter, the best match); on the same node
        the highlight stays on the symbol it was on (each tab keeps its own), so a toggled symbol is where the
        highlight is."""
        lst = self.list
        if space != lst.space:  # a tab switch
            self._highlight[lst.space] = lst.highlighted_symbol()
            lst.space = space
            lst.names, lst.highlighted = [], None
        self.space = space
        self.checked = set(checked)
        self.query_one("#tabs", Tabs).active = f"tab-{space}"
        lst.show_names(ordered(self.spaces[space], self.query_text, self.checked), self.checked)
        keep = self._highlight.pop(space, None)
        if node != self._node:
            self._node, self._highlight = node, {}
            if lst.names and lst.highlighted != 0:
                lst.highlighted = 0
                lst.scroll_to(y=0, animate=False)
                lst.refresh()
        elif keep in lst.names:
            lst.action_cursor(lst.names.index(keep) - (lst.highlighted or 0))
        # (the title changes with the tab only: a title that changed with every node would repaint the whole pane)
        self.set_title(f"{TAB_NAMES[space]} · ticked on top")

    def on_tabs_tab_activated(self, event: Tabs.TabActivated) -> None:
        event.stop()
        space = "task" if event.tab.id == "tab-task" else "perceptual"
        # a click on the tab (the key switches at once); an event left over from a switch that a later key (or the
        # resume) already undid is stale and ignored, or two quick `t` would end on the wrong tab
        if space != self.space and event.tab.id == self.query_one("#tabs", Tabs).active:
            self.post_message(self.SpaceChosen(space))

    @on(SymbolFilter.Changed, "#symfilter")
    def _filter_changed(self, event: SymbolFilter.Changed) -> None:
        """Every change of the filter puts the highlight on its first match (the exact match when there is one): a
        highlight left on the previous filter's symbol made Enter toggle a symbol the annotator did not mean."""
        event.stop()
        self.query_text = event.value.strip()
        self._highlight.clear()
        lst = self.list
        lst.highlighted = None
        lst.show_names(ordered(self.spaces[self.space], self.query_text, self.checked), self.checked)
        if lst.names and lst.highlighted != 0:
            lst.highlighted = 0
            lst.scroll_to(y=0, animate=False)
            lst.refresh()

    def on_symbol_filter_leave(self, event: SymbolFilter.Leave) -> None:
        event.stop()
        self.app.set_focus(self.list)  # at once: keys already queued must reach the new focus

    def on_symbol_filter_move(self, event: SymbolFilter.Move) -> None:
        event.stop()
        (self.list.action_cursor_up if event.delta < 0 else self.list.action_cursor_down)()

    def on_symbol_filter_toggle_highlighted(self, event: SymbolFilter.ToggleHighlighted) -> None:
        event.stop()
        symbol = self.list.highlighted_symbol()
        if symbol is not None:  # posted by the pane: a message the list posted from here would stop at the pane
            self.post_message(SymbolList.ToggleRequested(self.list, symbol))
