"""Every use of Textual's private internals by the annotation app, in one place, checked against one version.

The app's lists and parse tree avoid full-screen layouts (see `lpmtool.annotate.widgets`), and its filter box
takes a few keys before Textual's `Input` sees them. Textual offers no public hook for either, so the widgets
use these private methods -- and only through this module:

- ``Widget._scroll_update(virtual_size)``: update the scrollbars' thumbs and the scroll limits without asking
  for a layout (`scroll_update`);
- ``Tree._invalidate()`` and ``Tree._build()``: the points where `Tree` changes its content and then asks for a
  layout (`LayoutFreeTree` turns those layouts into repaints of the tree alone);
- ``Input._on_key(event)``: where `Input` inserts printable keys (`KeyInterceptInput` lets a subclass take
  Escape, Up, Down and Enter first).

`TEXTUAL_VERSION` is the version they were read in and tested with; ``tests/test_annotate_compat.py`` fails
when the installed Textual is another one or when any of these methods changed its signature, and says to
re-read them here (what to check is in each docstring). Nothing else in `lpmtool.annotate` may call a Textual
name that starts with an underscore; that test checks this too.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from textual import events
from textual.geometry import Region, Size
from textual.widget import Widget
from textual.widgets import Input, Tree

#: the Textual release these internals were read in (pyproject pins ``textual==8.2.8``)
TEXTUAL_VERSION = "8.2.8"

#: (class, private method, its parameters) that this module relies on: the test compares them with Textual's
PRIVATE_API: tuple[tuple[type, str, tuple[str, ...]], ...] = (
    (Widget, "_scroll_update", ("self", "virtual_size")),
    (Tree, "_invalidate", ("self",)),
    (Tree, "_build", ("self",)),
    (Input, "_on_key", ("self", "event")),
)


def scroll_update(widget: Widget, virtual_size: Size) -> None:
    """Refresh `widget`'s scrollbars and scroll limits for `virtual_size`, without a layout of the screen.

    Textual 8.2.8: ``Widget._scroll_update`` refreshes the scrollbars (visibility, window size, virtual size) and
    clamps the scroll position; it is what a layout calls after a virtual size changes.
    """
    widget._scroll_update(virtual_size)


class LayoutFreeTree(Tree):
    """`Tree` whose content changes repaint the tree alone instead of asking for a layout of the whole screen.

    For a tree whose box never depends on its content (height and width from CSS, fixed scrollbars). Textual
    8.2.8: ``Tree._invalidate`` (clears the line cache, after any node change) and ``Tree._build`` (rebuilds the
    tree lines, then sets the virtual size) both end in ``refresh(layout=True)``; while they run, such a layout
    request becomes a repaint plus `scroll_update`. Any other layout request goes through.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._content_changing = 0

    @contextmanager
    def _content_change(self) -> Iterator[None]:
        self._content_changing += 1
        try:
            yield
        finally:
            self._content_changing -= 1

    def _invalidate(self) -> None:
        with self._content_change():
            super()._invalidate()

    def _build(self) -> None:
        with self._content_change():
            super()._build()

    def refresh(self, *regions: Region, repaint: bool = True, layout: bool = False, recompose: bool = False):
        if layout and self._content_changing and not recompose and self.is_mounted:
            layout = False
            scroll_update(self, self.virtual_size)  # the scrollbar's thumb and the scroll limits
        return super().refresh(*regions, repaint=repaint, layout=layout, recompose=recompose)


class KeyInterceptInput(Input):
    """`Input` that offers every key to `intercept_key` before Input's own handling (printable keys inserted).

    Textual 8.2.8: ``Input._on_key`` inserts a printable key's character; Escape, Up, Down and Enter reach the
    bindings after it. A subclass returns True from `intercept_key` for the keys it takes: they are stopped and
    their default handling prevented.
    """

    def intercept_key(self, event: events.Key) -> bool:
        return False

    async def _on_key(self, event: events.Key) -> None:
        if self.intercept_key(event):
            event.stop()
            event.prevent_default()
            return
        await super()._on_key(event)
