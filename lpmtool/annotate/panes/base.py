"""What every pane of the annotation screen shares: a numbered title in its border, a border and title that light up
while the focus is inside it, and its place in the Tab order."""

from __future__ import annotations

from rich.text import Text
from textual.containers import Vertical
from textual.widget import Widget
from textual.widgets import Static


class Pane(Vertical):
    """A titled pane. Subclasses set `NUMBER` (its place in the Tab order, shown before the title) and `NAME`,
    and say which widget takes the focus when Tab reaches them (`focus_target`)."""

    NUMBER = 0
    NAME = ""
    DEFAULT_CSS = """
    Pane {
        border: round $primary-darken-2;
        border-title-color: $text-muted;
        border-subtitle-color: $text-muted;
        padding: 0 0;
    }
    Pane:focus-within {
        border: round $accent;
        border-title-color: $text;
        border-title-background: $accent;
        border-title-style: bold;
    }
    """

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._title = ""
        self.set_title("")

    @property
    def label(self) -> str:
        """The pane's number and name, as Tab and the footer call it."""
        return f"{self.NUMBER} {self.NAME}"

    def set_title(self, detail: str) -> None:
        """The border title: the number and name, then what the pane shows now (repaints only the border)."""
        title = f" {self.label}{f' · {detail}' if detail else ''} "
        if title != self._title:
            self._title = title
            self.border_title = title

    def focus_target(self) -> Widget | None:
        """The widget that takes the focus when Tab (or a key) brings the focus to this pane."""
        return next((w for w in self.query("*") if w.focusable), None)


def put(widget: Static, content: Text | str) -> None:
    """Update a fixed-size Static without a layout pass, and only when its content changed: a relayout repaints
    the whole screen, which is most of a keystroke's cost."""
    key = content.markup if isinstance(content, Text) else str(content)
    if getattr(widget, "_put_key", None) == key:
        return
    widget._put_key = key
    widget.update(content, layout=False)
