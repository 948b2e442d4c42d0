"""The key footer: as many of the shown keys as fit the width, recomputed on every resize and focus change.

Textual's `Footer` lays its keys out once per bindings change, skips that change while the terminal reports that
it lost the focus, and scrolls sideways instead of choosing what fits; after a resize 160×48 → 100×30 → 160×48 it
could stay as it was at 100 columns. This footer renders one line from the bindings on every paint, so it always
matches the terminal's width and the focused pane: first help and quit, then where Tab goes (the panes' Tab order,
`lpmtool.annotate.panes`), then the focused pane's own keys, then the app's most used ones.
"""

from __future__ import annotations

from collections.abc import Iterable

from rich.text import Text
from textual.app import RenderResult
from textual.widget import Widget

#: the app's keys that always come first (by binding id)
FIRST = ("help", "quit")


class KeyFooter(Widget):
    """One line of ``key description`` pairs; the items that do not fit are left out whole (F1 lists every key)."""

    _shown = Text()  # the line last computed, and for which width (-1: compute it again)
    _width = -1

    DEFAULT_CSS = """
    KeyFooter { height: 1; background: $footer-background; color: $footer-foreground; }
    """

    def on_mount(self) -> None:
        self.screen.bindings_updated_signal.subscribe(self, self._bindings_changed)
        self.watch(self.screen, "focused", self._bindings_changed, init=False)

    def on_unmount(self) -> None:
        self.screen.bindings_updated_signal.unsubscribe(self)

    def _bindings_changed(self, *_: object) -> None:
        # Textual says the bindings changed after most keys: compute the line once, repaint only if it changed
        text = fit(self.items(), self.size.width)
        if text.plain != self._shown.plain:
            self._shown, self._width = text, self.size.width
            self.refresh()

    def on_resize(self) -> None:
        self.recompute()

    def recompute(self) -> None:
        """Compute the line again on the next paint (the width changed, or something the items depend on)."""
        self._width = -1
        self.refresh()

    def items(self) -> list[tuple[str, str]]:
        """(key, description) of every key the footer would show, in order, before fitting them to the width."""
        app = self.app
        first: list[tuple[str, str]] = []
        pane: list[tuple[str, str]] = []
        rest: list[tuple[str, str]] = []
        seen: set[str] = set()
        for namespace, binding, enabled, _tooltip in self.screen.active_bindings.values():
            if not binding.show or not enabled or binding.action in seen:
                continue
            seen.add(binding.action)
            item = (app.get_key_display(binding), binding.description)
            if binding.id in FIRST:
                first.append(item)
            elif namespace is app or namespace is self.screen:
                rest.append(item)
            else:
                pane.append(item)
        first.sort(key=lambda item: 0 if item[1] == "Help" else 1)
        tab = self._tab_hint()
        return first + ([tab] if tab else []) + pane + rest

    def _tab_hint(self) -> tuple[str, str] | None:
        hint = getattr(self.app, "tab_hint", None)
        return hint() if callable(hint) else None

    def render(self) -> RenderResult:
        if self._width != self.size.width:
            self._shown, self._width = fit(self.items(), self.size.width), self.size.width
        return self._shown


def fit(items: Iterable[tuple[str, str]], width: int) -> Text:
    """`items` as `` key description`` pairs, two spaces apart, as many whole ones as fit in `width` cells."""
    text = Text(no_wrap=True, overflow="crop")
    for key, description in items:
        piece = Text.assemble(" ", (key, "bold"), f" {description} ")
        if text.cell_len + piece.cell_len > width:
            break
        text.append_text(piece)
    return text

