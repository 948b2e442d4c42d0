"""Opening, the terminal's size, resuming, signals and closing of the annotation app: a mixin of `lpmtool.annotate.app.AnnotateApp`.

Opening loads the session with the garbage collector paused (`_open_session`), resumes where the annotator left
(`annotators/NAME.resume.json`), fits the scene pane to the terminal's height (or says the terminal is too small),
and takes SIGINT, SIGTERM and SIGHUP over so that each ends the app like a quit
that cannot ask (`_catch_signals`). Closing writes the resume point, retries pending edits and gives the lock back.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import signal
import time
from typing import Any

from rich.text import Text
from textual import events, work
from textual.css.query import NoMatches
from textual.keys import key_to_character
from textual.widgets import Static

from lpmtool.annotate.panes import TreePane
from lpmtool.annotate.screens import ConfirmQuitScreen, ErrorScreen, HelpScreen
from lpmtool.annotate.widgets import ObjectTable, SymbolFilter
from lpmtool.annotate_core.review import SuggestionReview
from lpmtool.annotate_core.session import AnnotationSession, open_session
from lpmtool.errors import BadInput

MIN_SIZE = (100, 30)  # below this the app shows how big the terminal must be
SCENE_HEIGHT = (12, 24)  # the scene pane's lines: the least, and the most (a 20-object table, header, border)
MIDDLE_LINES = 23  # the rest of the screen at the least: bars, the suggestion and the tree of an 11-node parse
SYMBOL_COLUMNS = (34, 40, 120)  # the symbol pane's width below 120 columns, and from there on
RESUME_EVERY_S = 3.0  # how often the resume point is written when it moved (and always on quit)
#: the exit code for each signal that ends the app (saving first): 128 + the signal's number, as a shell reports it
SIGNAL_EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}


def _has_terminal() -> bool:
    """Whether a person can see the app and answer it (stdin and stdout are a terminal)."""
    import sys

    return all(stream is not None and stream.isatty() for stream in (sys.__stdin__, sys.__stdout__))


class Lifecycle:
    """The app from mount to exit (see the module docstring)."""

    def on_mount(self) -> None:
        try:
            t0 = time.perf_counter()
            self.session, opened = self._open_session()
            self.timings["open_session_s"] = time.perf_counter() - t0
        except BadInput as exc:
            self.error = str(exc)
            if not self.is_headless and not _has_terminal():
                self.exit(2, return_code=2)  # nobody could read the screen or press q: the command says it
                return
            self.push_screen(ErrorScreen(self.error))
            return
        s = self.session
        self.review = SuggestionReview(s)
        self.query_one("#title", Static).update(
            Text.assemble(("lpmtool annotate ", "bold"), f"{opened.corpus_dir} · annotator ",
                          (opened.annotator, "bold"), f" · others: {', '.join(opened.others) or 'none'}"))
        notes = [opened.repaired] if opened.repaired else []
        notes += opened.warnings + s.orphans[:3]
        if notes:
            self.notify("\n".join(notes), title="annotator file", severity="warning", timeout=8)
        # a new annotator in uncertainty order starts at the least confident instruction, once it is known
        self.apply_filter("all", first=self.order != "corpus" and s.resume_point() is None)
        self.set_focus(self._active_list())
        self._catch_signals()
        resumed = self._resume()
        self._shown_at_open = self.current
        self._set_message(f"{resumed}F1 or ? shows the keys, Tab goes from pane to pane")
        self.set_interval(RESUME_EVERY_S, self._save_resume_point)
        self._check_size(self.size.width, self.size.height)

    def on_resize(self, event: events.Resize) -> None:
        self._check_size(event.size.width, event.size.height)

    def _check_size(self, width: int, height: int) -> None:
        """Below `MIN_SIZE`, one message says how big the terminal must be; above it the scene pane grows with
        the height (up to a 20-object table) and the instruction list with the width (CSS)."""
        small = width < MIN_SIZE[0] or height < MIN_SIZE[1]
        if small:
            self._put("#too-small", Text.assemble(
                ("lpmtool annotate needs a terminal of at least ", "bold"), (f"{MIN_SIZE[0]}×{MIN_SIZE[1]}", "bold"),
                f"\nthis one is {width}×{height}: enlarge the window (or reduce the font size).\n"
                "Everything is saved; q quits."))
        main = self.screen_stack[0] if self.screen_stack else None
        if main is None:
            return
        if small != self._too_small:
            self._too_small = small
            main.set_class(small, "-too-small")
        try:
            scene = main.query_one("#scene")
            symbols = main.query_one("#right")
        except NoMatches:
            return
        # the symbol pane gives the tree 6 more columns on a narrow terminal (its longest names still fit)
        columns = SYMBOL_COLUMNS[0] if width < SYMBOL_COLUMNS[2] else SYMBOL_COLUMNS[1]
        if symbols.styles.width is None or symbols.styles.width.value != columns:
            symbols.styles.width = columns
        # the table's rows and header and the pane's border; at least the picture's height
        wanted = max(SCENE_HEIGHT[0], min(SCENE_HEIGHT[1], self._scene_rows + 3))
        lines = max(SCENE_HEIGHT[0], min(wanted, height - MIDDLE_LINES))
        if scene.styles.height is None or scene.styles.height.value != lines:
            scene.styles.height = lines

    def _resume(self) -> str:
        """Reopen where this annotator left: instruction, node and tab (``annotators/<name>.resume.json``)."""
        point = self.session.resume_point()
        if point is None:
            return "ready: "
        idx, address, space = point
        self._goto(idx)
        if address != self.address:
            self.address = address
            self.query_one(TreePane).move_cursor(address)
        if space != self.space:
            self._switch_to(space)
        else:
            self._sync_node()
        self._resume_saved = (self.iid, self.address, self.space)
        return f"resumed at {self.iid} {self.address} ({'Γ^S' if space == 'task' else 'Γ^P'}): "

    def _catch_signals(self) -> None:
        """SIGINT (``kill -INT``, or Ctrl-C where the terminal still sends it as a signal), SIGTERM and SIGHUP end
        the app like a quit that cannot ask: pending edits get one more try, the resume point is written, the app
        leaves through Textual's own shutdown (which restores the terminal: main screen, cursor, no mouse mode)
        and the command says why and exits with 128 + the signal (`SIGNAL_EXIT`). Without these handlers SIGINT
        was a silent exit 0 (asyncio's handler) and SIGTERM or SIGHUP killed the process inside the alternate
        screen."""
        loop = asyncio.get_running_loop()
        for signum, code in SIGNAL_EXIT.items():
            with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):  # not the main thread
                loop.add_signal_handler(signum, self._interrupted, code)
                self._signals.append(signum)

    def _interrupted(self, code: int = 130) -> None:
        s = self.session
        if s is not None and s.pending and not s.flush():
            what = {129: "hung up", 143: "terminated"}.get(code, "interrupted")
            self.exit_message = (f"{what} with {s.pending} unsaved edit(s) left out of {s.log_path} "
                                 f"({s.status.error})")
        self._leave(code)

    def _release_signals(self) -> None:
        while self._signals:
            signum = self._signals.pop()
            with contextlib.suppress(Exception):
                asyncio.get_running_loop().remove_signal_handler(signum)

    def _save_resume_point(self, *, now: bool = False) -> None:
        """Write the resume point when it moved: in a thread while annotating (an fsync must not stall a key),
        at once when quitting."""
        if self.session is None or self.current is None:
            return
        point = (self.iid, self.address, self.space)
        if point == self._resume_saved:
            return
        if now:
            self._write_resume_point(point)
        else:
            self._write_resume_point_in_thread(point)

    def _write_resume_point(self, point: tuple[str, str, str]) -> None:
        if self.session.save_resume_point(*point):
            self._resume_saved = point

    @work(thread=True, exclusive=True, group="resume")
    def _write_resume_point_in_thread(self, point: tuple[str, str, str]) -> None:
        self._write_resume_point(point)

    # -- terminal size ----------------------------------------------------------------------------------------
    def _open_session(self) -> tuple[AnnotationSession, Any]:
        """Load the suggesters (the trained LPM) and open the session with the cyclic garbage collector off,
        then freeze what is alive.

        A 10,000-instruction corpus is about a million small containers that live as long as the app and hold
        no cycles; left to the collector, they were traversed again by its young, middle and full collections
        right after loading (~0.5 s of the opening) and by every later full collection (a stall inside some
        keystroke). `gc.freeze` moves them out of the collector's sight; reference counting still frees what is
        dropped, and `_close` unfreezes, so an app that ends (in the tests, many per process) leaks nothing.
        """
        was_enabled = gc.isenabled()
        gc.disable()
        try:
            if self.suggesters is None:
                from lpmtool.annotate_core.suggest import default_suggesters

                self.suggesters = default_suggesters()
            return open_session(self.corpus_dir, self.annotator, blank=self.blank,
                                scene_objects=self.scene_objects, suggesters=self.suggesters)
        finally:
            gc.freeze()
            self._frozen = True
            if was_enabled:
                gc.enable()

    # -- instruction list -------------------------------------------------------------------------------------
    def _leave(self, code: int) -> None:
        self._close()
        self.exit(code, return_code=code)

    def _close(self) -> None:
        self._release_signals()
        if self.session is not None:
            if self.session.log.lock.held:
                self._save_resume_point(now=True)
                self.session.flush()
            self.session.log.release()
        if self._frozen:
            self._frozen = False
            gc.unfreeze()

    def on_unmount(self) -> None:
        self._close()

    # -- scene ------------------------------------------------------------------------------------------------
    async def on_event(self, event: events.Event) -> None:
        """Escape followed quickly by a key reaches Textual as one ``alt+<key>`` (the terminal sends ESC and the
        key as one escape sequence): handle it as the Escape and then the key, so that the key is never lost."""
        if isinstance(event, events.Key) and event.key.startswith("alt+") and not event.is_forwarded:
            rest = event.key[4:]
            char = key_to_character(rest)
            if char is not None and char.isprintable() and "+" not in rest:
                self._escape_now()
                await super().on_event(events.Key(rest, char))
                return
        await super().on_event(event)

    def _escape_now(self) -> None:
        """What Escape does, at once (not after the keys already queued)."""
        if isinstance(self.screen, (HelpScreen, ConfirmQuitScreen)):
            self.screen.dismiss(None if isinstance(self.screen, HelpScreen) else "stay")
        elif isinstance(self.focused, SymbolFilter):
            self.set_focus(self._active_list())
        elif isinstance(self.focused, ObjectTable):
            self._object_leave()
