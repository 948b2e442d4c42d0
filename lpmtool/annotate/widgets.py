"""The app's small widgets: the checkable symbol list and the symbol filter box."""

from __future__ import annotations

from textual import events
from textual.message import Message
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

    def _toggle_highlighted_selection(self) -> None:
        if self.highlighted is not None:
            self.post_message(self.ToggleRequested(self, self.get_option_at_index(self.highlighted).value))

    def highlighted_symbol(self) -> str | None:
        if self.highlighted is None or not self.names:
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
