"""Pane 1, the instruction list: the list filter and order above a virtualised list of every instruction kept."""

from __future__ import annotations

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.message import Message
from textual.widgets import Static

from lpmtool.annotate.panes.base import Pane, put
from lpmtool.annotate.widgets import InstructionList
from lpmtool.annotate_core.session import FILTERS, ORDERS


class InstructionsPane(Pane):
    """The instructions the list filter keeps, in the app's order (`✓` reviewed, `✎` touched, `·` untouched).

    ↑/↓ (or a click) show another instruction at once (`Chosen`); Enter moves on to the parse tree."""

    NUMBER, NAME = 1, "Instructions"
    BINDINGS = [Binding("enter", "to_tree", "Annotate it", id="instructions-enter",
                        tooltip="Go to the parse tree of the highlighted instruction", priority=True)]

    class Chosen(Message):
        """The highlight moved to row `position` of the list."""

        def __init__(self, position: int) -> None:
            super().__init__()
            self.position = position

    class ToTree(Message):
        pass

    def compose(self) -> ComposeResult:
        yield Static("", id="filter-label")
        yield InstructionList(self.prompt, id="instructions")

    @property
    def list(self) -> InstructionList:
        return self.query_one("#instructions", InstructionList)

    def prompt(self, idx: int) -> Text:
        """One row: the mark, the id, the text (cut at the pane's edge)."""
        s = self.app.session
        inst = s.instructions[idx]
        mark = "✓" if s.is_reviewed(inst.id) else ("✎" if s.touched(inst.id) else "·")
        style = "green" if mark == "✓" else ("yellow" if mark == "✎" else "")
        text = Text.assemble((mark, style), f" {inst.id}  ", (inst.text, "dim" if mark == "✓" else ""))
        text.no_wrap, text.overflow = True, "ellipsis"
        return text

    def show_label(self, filter_id: str, count: int, order: str, *, has_confidence: bool,
                   computing: bool) -> None:
        """The list filter, how many it keeps and the order, above the list (and in the pane's title)."""
        label = Text.assemble("list: ", (FILTERS[filter_id], "bold"), f" ({count})  f/F8 changes")
        needs_confidence = filter_id == "lowconf" or order == "uncertainty"
        if needs_confidence and not has_confidence:
            label.append("\nno trained model: no confidences" + (", corpus order" if order != "corpus" else ""),
                         style="yellow")
        elif computing:
            label.append("\norder: computing model confidence …", style="yellow")
        elif order != "corpus":
            label.append("\norder: ")
            label.append(ORDERS[order].replace("least model confidence", "least confident"), style="bold")
            label.append(" · O")
        self.set_label(label)
        self.set_title(f"{count} {FILTERS[filter_id]}" if filter_id != "all" else f"{count}")

    def set_label(self, label: Text) -> None:
        label.no_wrap, label.overflow = True, "ellipsis"
        put(self.query_one("#filter-label", Static), label)

    def show_rows(self, rows: list[int], position: int | None = None) -> None:
        self.list.set_rows(rows, position)

    def move_to(self, position: int) -> None:
        self.list.move_to(position, notify=False)

    def refresh_row(self, position: int) -> None:
        self.list.refresh_row(position)

    def on_instruction_list_highlighted(self, event: InstructionList.Highlighted) -> None:
        event.stop()
        self.post_message(self.Chosen(event.position))

    def action_to_tree(self) -> None:
        self.post_message(self.ToTree())
