"""The app's widgets: the checkable symbol list, the symbol filter box, the virtualised instruction list, the
parse tree and the object table."""

from __future__ import annotations

from collections.abc import Callable

from rich.segment import Segment
from rich.text import Text
from textual import events
from textual.binding import Binding
from textual.geometry import Region, Size
from textual.message import Message
from textual.scroll_view import ScrollView
from textual.strip import Strip
from textual.widgets import DataTable

from lpmtool.annotate.compat import KeyInterceptInput, LayoutFreeTree, scroll_update


def set_rows_without_layout(view: ScrollView, rows: int) -> None:
    """Give a list view `rows` lines without re-laying out the screen.

    Assigning `virtual_size` asks for a layout of the whole screen (it may change the scrollbars), which repaints
    every widget; the lists here have a fixed box and a fixed vertical scrollbar (``overflow-y: scroll``), so only
    the scrollbar's thumb and the scroll limits need updating, and the view repaints itself.
    """
    size = Size(view.size.width or 30, rows)
    if size != view.virtual_size:
        view.set_reactive(ScrollView.virtual_size, size)
        if view.is_mounted:
            scroll_update(view, size)
    view.refresh()


def scroll_row_into_view(view: ScrollView, row: int | None) -> None:
    """Scroll a one-line-per-row view just enough that `row` is visible (nothing when it already is)."""
    if row is None:
        return
    top, height = int(view.scroll_offset.y), max(1, view.size.height)
    if row < top:
        view.scroll_to(y=row, animate=False)
    elif row >= top + height:
        view.scroll_to(y=row - height + 1, animate=False)


class SymbolList(ScrollView, can_focus=True):
    """A checkable list of symbol names, virtualised (Γ^S has ~1,200 symbols for a 20-object scene; Textual's
    SelectionList measures every option on each layout, which made a tab switch cost a third of a second).

    Space/Enter/click do not toggle by themselves: they ask the app (`ToggleRequested`), which validates the
    edit, saves it and then sets the checkmarks from the session, so what the list shows is always what is in
    the annotator's file.
    """

    BINDINGS = [
        Binding("up", "cursor_up", "Up", show=False),
        Binding("down", "cursor_down", "Down", show=False),
        Binding("home", "cursor(-1000000)", "First", show=False),
        Binding("end", "cursor(1000000)", "Last", show=False),
        Binding("space,enter", "request_toggle", "Toggle", show=False),
    ]
    DEFAULT_CSS = """
    SymbolList { background: $surface; overflow-y: scroll; overflow-x: hidden; }
    SymbolList > .symbol-list--cursor { background: $accent 40%; }
    SymbolList:focus > .symbol-list--cursor { background: $accent 70%; text-style: bold; }
    SymbolList > .symbol-list--checked { color: $success; text-style: bold; }
    """
    COMPONENT_CLASSES = {"symbol-list--cursor", "symbol-list--checked"}

    class ToggleRequested(Message):
        def __init__(self, symbol_list: SymbolList, symbol: str) -> None:
            super().__init__()
            self.symbol_list = symbol_list
            self.symbol = symbol

    def __init__(self, space: str, **kwargs) -> None:
        super().__init__(**kwargs)
        self.space = space
        self.names: list[str] = []  # the options shown, in order
        self.checked: set[str] = set()
        self.highlighted: int | None = None

    @property
    def selected(self) -> list[str]:
        """The checked names among those shown, in list order."""
        return [n for n in self.names if n in self.checked]

    @property
    def option_count(self) -> int:
        return len(self.names)

    def highlighted_symbol(self) -> str | None:
        if self.highlighted is None or not 0 <= self.highlighted < len(self.names):
            return None
        return self.names[self.highlighted]

    def show_names(self, names: list[str], checked: set[str]) -> None:
        """Replace the options (keeping the highlighted symbol when it is still shown) and the checkmarks."""
        if names != self.names:
            keep = self.highlighted_symbol()
            self.names = list(names)
            self.highlighted = (self.names.index(keep) if keep in self.names else 0) if self.names else None
            set_rows_without_layout(self, len(self.names))
            self.scroll_to(y=0, animate=False)
            self._scroll_to_highlight()
            self.checked = set(checked)
            self.refresh()
        else:
            self.set_checked(checked)

    def set_checked(self, checked: set[str]) -> None:
        if checked != self.checked:
            self.checked = set(checked)
            self.refresh()

    def _scroll_to_highlight(self) -> None:
        scroll_row_into_view(self, self.highlighted)

    def action_cursor(self, delta: int) -> None:
        if not self.names:
            return
        old = self.highlighted or 0
        self.highlighted = max(0, min(len(self.names) - 1, old + delta))
        self._scroll_to_highlight()
        self.refresh()

    def action_cursor_up(self) -> None:
        self.action_cursor(-1)

    def action_cursor_down(self) -> None:
        self.action_cursor(1)

    def action_page_up(self) -> None:
        self.action_cursor(-max(1, self.size.height - 1))

    def action_page_down(self) -> None:
        self.action_cursor(max(1, self.size.height - 1))

    def action_request_toggle(self) -> None:
        sym = self.highlighted_symbol()
        if sym is not None:
            self.post_message(self.ToggleRequested(self, sym))

    def on_resize(self) -> None:
        self.virtual_size = Size(self.size.width, len(self.names))

    def render_lines(self, crop: Region) -> list[Strip]:
        # the styles once per repaint, not once per line: `rich_style` walks every ancestor's CSS each time
        base = self.rich_style
        self._styles = (base, base + self.get_component_rich_style("symbol-list--checked"),
                        self.get_component_rich_style("symbol-list--cursor"))
        return super().render_lines(crop)

    def render_line(self, y: int) -> Strip:
        row = int(self.scroll_offset.y) + y
        width = self.size.width
        base, checked, cursor = self._styles
        if row >= len(self.names):
            return Strip.blank(width, base)
        name = self.names[row]
        on = name in self.checked
        style = checked if on else base
        if row == self.highlighted:
            style = style + cursor
        text = f" {'[x]' if on else '[ ]'} {name}"
        return Strip([Segment(text, style)]).crop(0, width).adjust_cell_length(width, style)

    def on_click(self, event: events.Click) -> None:
        row = int(self.scroll_offset.y) + event.y
        if 0 <= row < len(self.names):
            self.highlighted = row
            self.refresh()
            self.post_message(self.ToggleRequested(self, self.names[row]))


class SymbolFilter(KeyInterceptInput):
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

    def intercept_key(self, event: events.Key) -> bool:
        if event.key == "escape":
            self.post_message(self.Leave())
        elif event.key in ("up", "down"):
            self.post_message(self.Move(-1 if event.key == "up" else 1))
        elif event.key == "enter":
            self.post_message(self.ToggleHighlighted())
        else:
            return False
        return True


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
    InstructionList { background: $surface; overflow-y: scroll; overflow-x: hidden; }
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
        set_rows_without_layout(self, len(self.rows))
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
        scroll_row_into_view(self, self.position)

    def action_cursor(self, delta: int) -> None:
        if self.position is not None:
            self.move_to(self.position + delta)

    def on_resize(self) -> None:
        self.virtual_size = Size(self.size.width, len(self.rows))

    def render_lines(self, crop: Region) -> list[Strip]:
        base = self.rich_style  # once per repaint (see SymbolList.render_lines)
        self._styles = (base, base + self.get_component_rich_style("instruction-list--cursor"))
        return super().render_lines(crop)

    def render_line(self, y: int) -> Strip:
        position = int(self.scroll_offset.y) + y
        width = self.size.width
        base, cursor = self._styles
        if position >= len(self.rows):
            return Strip.blank(width, base)
        text = self.prompt(self.rows[position])
        style = cursor if position == self.position else base
        segments = list(text.render(self.app.console))
        return Strip(segments).crop(0, width).adjust_cell_length(width, base).apply_style(style)

    def on_click(self, event: events.Click) -> None:
        self.move_to(int(self.scroll_offset.y) + event.y)


class PhraseTree(LayoutFreeTree):
    """Textual's `Tree` for the instruction's parse tree, without the screen re-layout its content changes ask for.

    Showing another instruction replaces every node, and `Tree` then asks for a layout of the whole screen (its
    line cache is invalidated, its virtual size changes), which repaints every widget: about half of the cost of
    ``n``/``p``. The tree's box never depends on its content here -- its height and width come from the app's
    CSS and its scrollbars are fixed (vertical always, horizontal never; long labels are cut at the edge) -- so
    those layouts are turned into repaints of the tree alone (`lpmtool.annotate.compat.LayoutFreeTree`).
    """

    DEFAULT_CSS = """
    PhraseTree { overflow-y: scroll; overflow-x: hidden; }
    """


class ObjectTable(DataTable):
    """The scene's object table (every object; it scrolls). With `o` it takes the focus and a row cursor, so that
    objects are chosen where their ids, kinds and colours are shown instead of by typing symbol names:

    - digits jump to an object by its number (``1`` ``5`` typed within a second: o15);
    - Space or Enter asks the app to toggle ``object:<id>`` of the row on the node, ``p`` to toggle
      ``constraint:pick(<id>)`` (`Toggle`);
    - Escape gives the focus back (`Leave`). The app's node keys (j/k, c, x, t, ...) keep working meanwhile.
    """

    BINDINGS = [
        Binding("space,enter", "toggle_object", "Toggle object", show=False),
        Binding("p", "toggle_pick", "Toggle pick constraint", show=False),
        Binding("escape", "leave", "Back", show=False),
    ]
    TYPE_AHEAD_S = 1.0

    class Toggle(Message):
        def __init__(self, symbol: str) -> None:
            super().__init__()
            self.symbol = symbol

    class Leave(Message):
        pass

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._typed = ""
        self._typed_at = 0.0

    def _row_object(self) -> str | None:
        if self.cursor_type != "row" or not self.row_count:
            return None
        key = self.coordinate_to_cell_key(self.cursor_coordinate).row_key
        return None if key.value is None else str(key.value)

    def action_toggle_object(self) -> None:
        if (oid := self._row_object()) is not None:
            self.post_message(self.Toggle(f"object:{oid}"))

    def action_toggle_pick(self) -> None:
        if (oid := self._row_object()) is not None:
            self.post_message(self.Toggle(f"constraint:pick({oid})"))

    def action_leave(self) -> None:
        self.post_message(self.Leave())

    def on_key(self, event: events.Key) -> None:
        if self.cursor_type != "row" or not (event.character or "").isdigit():
            self._typed = ""  # any other key ends a number
            return
        import time

        now = time.monotonic()
        typed = (self._typed if now - self._typed_at < self.TYPE_AHEAD_S else "") + event.character
        # "1" then "5" is o15 when there is one; otherwise the new digit starts a new number
        for attempt in dict.fromkeys((typed, event.character)):
            index = self._row_of_number(attempt)
            if index is not None:
                self._typed, self._typed_at = attempt, now
                self.move_cursor(row=index)
                break
        event.stop()
        event.prevent_default()

    def _row_of_number(self, number: str) -> int | None:
        for index, row in enumerate(self.ordered_rows):
            if row.key.value is not None and str(row.key.value).lstrip("o") == number:
                return index
        return None
