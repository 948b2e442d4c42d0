"""Pane 3, the suggestion as a difference from the node: symbols to add and symbols to remove, each accepted or
rejected alone (`lpmtool.annotate_core.review`)."""

from __future__ import annotations

from rich.segment import Segment
from rich.style import Style
from textual.app import ComposeResult
from textual.binding import Binding
from textual.geometry import Region
from textual.message import Message
from textual.scroll_view import ScrollView
from textual.strip import Strip

from lpmtool.annotate.panes.base import Pane
from lpmtool.annotate.widgets import scroll_row_into_view, set_rows_without_layout
from lpmtool.annotate_core.review import Difference

ADD, REMOVE, NOTE = Style(color="green", bold=True), Style(color="red", bold=True), Style(dim=True)


class DiffList(ScrollView, can_focus=True):
    """The differences, one a line (``+ symbol`` to add, ``− symbol`` to remove), with a highlight; or one note
    when there is none. Fixed box, no layout on change (see `set_rows_without_layout`)."""

    BINDINGS = [
        Binding("up", "cursor(-1)", "Up", show=False),
        Binding("down", "cursor(1)", "Down", show=False),
    ]
    DEFAULT_CSS = """
    DiffList { background: $surface; overflow-y: auto; overflow-x: hidden; }
    DiffList > .diff-list--cursor { background: $accent 30%; }
    DiffList:focus > .diff-list--cursor { background: $accent 70%; text-style: bold; }
    """
    COMPONENT_CLASSES = {"diff-list--cursor"}

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.differences: list[Difference] = []
        self.note = ""
        self.highlighted = 0

    def show(self, differences: list[Difference], note: str) -> None:
        """New differences (the highlight stays on the same row number, so that accepting the first of several
        leaves it on the next), or a note when there are none."""
        if differences == self.differences and note == self.note:
            return
        self.differences, self.note = list(differences), note
        self.highlighted = max(0, min(self.highlighted, len(self.differences) - 1))
        set_rows_without_layout(self, max(1, len(self.differences)))
        scroll_row_into_view(self, self.highlighted)
        self.refresh()

    def highlighted_difference(self) -> Difference | None:
        return self.differences[self.highlighted] if self.differences else None

    def action_cursor(self, delta: int) -> None:
        if self.differences:
            self.highlighted = max(0, min(len(self.differences) - 1, self.highlighted + delta))
            scroll_row_into_view(self, self.highlighted)
            self.refresh()

    def render_lines(self, crop: Region) -> list[Strip]:
        self._styles = (self.rich_style, self.get_component_rich_style("diff-list--cursor"))
        return super().render_lines(crop)

    def render_line(self, y: int) -> Strip:
        row = int(self.scroll_offset.y) + y
        width = self.size.width
        base, cursor = self._styles
        if not self.differences:
            return Strip([Segment(f" {self.note}", base + NOTE)] if row == 0 else []).adjust_cell_length(width, base)
        if row >= len(self.differences):
            return Strip.blank(width, base)
        d = self.differences[row]
        style = base + (ADD if d.add else REMOVE) + (cursor if row == self.highlighted else Style())
        what = "suggested, not on the node" if d.add else "on the node, not suggested"
        segments = [Segment(f" {d} ", style), Segment(f" {what}", base + NOTE)]
        return Strip(segments).crop(0, width).adjust_cell_length(width, base)


class SuggestionPane(Pane):
    """What the suggestion (rules, or the trained LPM: `s` switches) would change on the node. Space/Enter here,
    or `+` anywhere, accepts the highlighted difference; Delete here, or `-` anywhere, rejects it (the node keeps
    its symbol, or goes on without it, and the difference is no longer listed); `a` accepts them all."""

    NUMBER, NAME = 3, "Suggestion"
    BINDINGS = [
        Binding("space,enter", "accept", "Accept this", id="suggestion-accept",
                tooltip="Apply the highlighted difference to the node (one saved edit)"),
        Binding("delete,backspace", "reject", "Reject this", id="suggestion-reject",
                tooltip="Keep the node as it is for the highlighted difference and stop listing it"),
    ]

    class Decided(Message):
        """Accept (`accept` True) or reject the `difference`."""

        def __init__(self, difference: Difference, accept: bool) -> None:
            super().__init__()
            self.difference = difference
            self.accept = accept

    def compose(self) -> ComposeResult:
        yield DiffList(id="suggestion")

    @property
    def diff(self) -> DiffList:
        return self.query_one("#suggestion", DiffList)

    def show(self, source: str, differences: list[Difference] | None, rejected: int) -> None:
        """The node's differences from `source`'s suggestion (None: nothing for this space). The title names only
        the source: a border title that changed on every node would repaint the whole pane on every key."""
        if differences is None:
            note = f"no {source} suggestion for this space"
        elif not differences:
            note = "= the node holds what is suggested" + (f" ({rejected} rejected)" if rejected else "")
        else:
            note = ""
        self.set_title(source)
        self.diff.show(differences or [], note)

    def decide(self, accept: bool) -> bool:
        """Ask the app to accept or reject the highlighted difference; False when there is none."""
        d = self.diff.highlighted_difference()
        if d is not None:
            self.post_message(self.Decided(d, accept))
        return d is not None

    def action_accept(self) -> None:
        self.decide(True)

    def action_reject(self) -> None:
        self.decide(False)
