"""The app's widgets: the checkable symbol list, the symbol filter box and the virtualised instruction list."""

from __future__ import annotations

from collections.abc import Callable

from rich.text import Text
from textual import events
from textual.binding import Binding
from textual.geometry import Region, Size
from textual.message import Message
from textual.scroll_view import ScrollView
from textual.strip import Strip
from textual.widgets import Input, SelectionList


class SymbolList(SelectionList[str]):
    """A checkable list of symbol names. Space/Enter/click do not toggle by themselves: they ask the app
    (`ToggleRequested`), which validates the edit, saves it and then sets the checkmarks from the session, so
    what the list shows is always what is in the annotator's file."""

    class ToggleRequested(Message):
        def __init__(self, symbol_list: SymbolList, symbol: str) -> None:
            super().__init__()
            self.symbol_list = symbol_list
            self.symbol = symbol

    def __init__(self, space: str, **kwargs) -> None:
        super().__init__(**kwargs)
        self.space = space
        self.names: list[str] = []  # the options shown, in order

    def _on_option_list_option_highlighted(self, event) -> None:
        # A highlight queued before the filter replaced the options may name an index that no longer exists:
        # SelectionList would raise on it (a crash when keys come in a burst). Drop such stale highlights.
        event.stop()
        event.prevent_default()  # Textual calls every class's handler along the MRO unless told not to
        if event.option_index < self.option_count:
            self.post_message(self.SelectionHighlighted(self, event.option_index))

    def _on_option_list_option_selected(self, event) -> None:
        event.stop()
        event.prevent_default()
        if self.highlighted is not None and self.highlighted < self.option_count:
            self._toggle_highlighted_selection()

    def _toggle_highlighted_selection(self) -> None:
        if self.highlighted is not None and self.highlighted < self.option_count:
            self.post_message(self.ToggleRequested(self, self.get_option_at_index(self.highlighted).value))

    def highlighted_symbol(self) -> str | None:
        if self.highlighted is None or not self.names or self.highlighted >= self.option_count:
            return None
        return self.get_option_at_index(self.highlighted).value

    def show_names(self, names: list[str], checked: set[str]) -> None:
        """Replace the options (only when they change: rebuilding 1,000+ Γ^S options is the slow path)."""
        if names == self.names:
            self.set_checked(checked)
            return
        keep = self.highlighted_symbol()
        self.clear_options()
        self.names = list(names)
        self.add_options([(n, n, n in checked) for n in names])
        if names:
            self.highlighted = names.index(keep) if keep in names else 0

    def set_checked(self, checked: set[str]) -> None:
        now = set(self.selected)
        for name in now - checked:
            self.deselect(name)
        for name in checked - now:
            if name in self._values:
                self.select(name)


class SymbolFilter(Input):
    """The type-to-filter box. Escape leaves it (back to the symbol list); Enter toggles the highlighted
    symbol; Up/Down move the list's highlight, so an annotator can filter, pick and toggle without leaving it."""

    class Leave(Message):
        pass

    class Move(Message):
        def __init__(self, delta: int) -> None:
            super().__init__()
            self.delta = delta

    class ToggleHighlighted(Message):
        pass

    async def _on_key(self, event: events.Key) -> None:
        if event.key == "escape":
            event.stop()
            event.prevent_default()
            self.post_message(self.Leave())
            return
        if event.key in ("up", "down"):
            event.stop()
            event.prevent_default()
            self.post_message(self.Move(-1 if event.key == "up" else 1))
            return
        if event.key == "enter":
            event.stop()
            event.prevent_default()
            self.post_message(self.ToggleHighlighted())
            return
        await super()._on_key(event)


class InstructionList(ScrollView, can_focus=True):
    """The instruction list, virtualised: it holds only corpus indices and renders the rows on screen, so
    10,000 instructions cost nothing until they are scrolled to (an OptionList measures every option)."""

    BINDINGS = [
        Binding("up", "cursor(-1)", "Up", show=False),
        Binding("down", "cursor(1)", "Down", show=False),
        Binding("home", "cursor(-1000000000)", "First", show=False),
        Binding("end", "cursor(1000000000)", "Last", show=False),
    ]
    DEFAULT_CSS = """
    InstructionList { background: $surface; }
    InstructionList > .instruction-list--cursor { background: $accent 40%; text-style: bold; }
    """
    COMPONENT_CLASSES = {"instruction-list--cursor"}

    class Highlighted(Message):
        def __init__(self, position: int) -> None:
            super().__init__()
            self.position = position

    def __init__(self, prompt: Callable[[int], Text], **kwargs) -> None:
        super().__init__(**kwargs)
        self.prompt = prompt
        self.rows: list[int] = []
        self.position: int | None = None

    @property
    def row_count(self) -> int:
        return len(self.rows)

    def set_rows(self, rows: list[int], position: int | None = None) -> None:
        self.rows = list(rows)
        self.position = (position if position is not None else 0) if self.rows else None
        self.virtual_size = Size(self.size.width or 30, len(self.rows))
        self._scroll_to_position()
        self.refresh()

    def move_to(self, position: int, notify: bool = True) -> None:
        if not self.rows:
            return
        position = max(0, min(len(self.rows) - 1, position))
        old, self.position = self.position, position
        if old is not None:
            self.refresh_row(old)
        self.refresh_row(position)
        self._scroll_to_position()
        if notify and old != position:
            self.post_message(self.Highlighted(position))

    def refresh_row(self, position: int) -> None:
        y = position - int(self.scroll_offset.y)
        if 0 <= y < self.size.height:
            self.refresh(Region(0, y, self.size.width, 1))

    def _scroll_to_position(self) -> None:
        if self.position is None:
            return
        top, height = int(self.scroll_offset.y), max(1, self.size.height)
        if self.position < top:
            self.scroll_to(y=self.position, animate=False)
        elif self.position >= top + height:
            self.scroll_to(y=self.position - height + 1, animate=False)

    def action_cursor(self, delta: int) -> None:
        if self.position is not None:
            self.move_to(self.position + delta)

    def on_resize(self) -> None:
        self.virtual_size = Size(self.size.width, len(self.rows))

    def render_line(self, y: int) -> Strip:
        position = int(self.scroll_offset.y) + y
        width = self.size.width
        base = self.rich_style
        if position >= len(self.rows):
            return Strip.blank(width, base)
        text = self.prompt(self.rows[position])
        style = base + self.get_component_rich_style("instruction-list--cursor") if position == self.position else base
        segments = list(text.render(self.app.console))
        return Strip(segments).crop(0, width).adjust_cell_length(width, base).apply_style(style)

    def on_click(self, event: events.Click) -> None:
        self.move_to(int(self.scroll_offset.y) + event.y)
