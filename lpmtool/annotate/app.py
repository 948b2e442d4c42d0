"""The annotation app: a Textual view over `lpmtool.annotate_core.AnnotationSession`.

Left: the instruction list (progress and list filter above it). Middle: the instruction's parse tree, one node per
phrase (type, words, address, and how many Γ^P / Γ^S symbols it holds), the suggestion for the selected node and
any problems. Right: the selected node's Γ^P and Γ^S as two tabs of checkable symbol lists under one
type-to-filter box. Bottom: the scene's picture with object ids, and its object table. Every edit goes through the
session, which saves it at once; the status line says so.

`create_app` is the one factory: ``lpmtool annotate`` and the tests both use it.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import re
import signal
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from rich.text import Text
from textual import events, on, work
from textual.app import App, ComposeResult
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.css.query import NoMatches
from textual.keys import key_to_character
from textual.widgets import DataTable, Static, Tab, Tabs, Tree

from lpmtool.annotate.footer import KeyFooter
from lpmtool.annotate.keys import bindings
from lpmtool.annotate.screens import ConfirmQuitScreen, ErrorScreen, HelpScreen
from lpmtool.annotate.widgets import InstructionList, ObjectTable, PhraseTree, SymbolFilter, SymbolList
from lpmtool.annotate_core.scene import OBJECT_COLUMNS, SceneSource, WorldScenes
from lpmtool.annotate_core.session import FILTERS, ORDERS, AnnotationSession, Edit, Suggester, open_session
from lpmtool.errors import BadInput

FILTER_ORDER = tuple(FILTERS)
PICTURE_SIZE = (40, 11)  # cells (width, lines) of the scene picture
OBJECT_WIDTHS = (4, 20, 7, 8, 6, 17)
MIN_SIZE = (100, 30)  # below this the app shows how big the terminal must be
SCENE_HEIGHT = (12, 24)  # the scene panel's lines: the least, and the most (a 20-object table and its header)
RESUME_EVERY_S = 3.0  # how often the resume point is written when it moved (and always on quit)
#: the exit code for each signal that ends the app (saving first): 128 + the signal's number, as a shell reports it
SIGNAL_EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}


def _has_terminal() -> bool:
    """Whether a person can see the app and answer it (stdin and stdout are a terminal)."""
    import sys

    return all(stream is not None and stream.isatty() for stream in (sys.__stdin__, sys.__stdout__))


def _natural(oid: str) -> tuple:
    return tuple(int(t) if t.isdigit() else t for t in re.split(r"(\d+)", oid))


class AnnotateApp(App[int]):
    """Label Γ^P and Γ^S per parse node, by keyboard; see `lpmtool.annotate.keys` for the keys."""

    CSS_PATH = "app.tcss"
    TITLE = "lpmtool annotate"
    ENABLE_COMMAND_PALETTE = False
    BINDINGS = bindings()

    def __init__(self, corpus_dir: str | Path | None = None, annotator: str | None = None, *, blank: bool = False,
                 scenes: SceneSource | None = None, scene_objects: Callable[[str], frozenset[str]] | None = None,
                 suggesters: Sequence[Suggester] | None = None, order: str = "corpus") -> None:
        super().__init__()
        if order not in ORDERS:
            raise BadInput(f"unknown instruction order {order!r} (use one of {', '.join(ORDERS)})")
        # no sliding tab underline or smooth scrolling: every frame of an animation is a full repaint, and an
        # annotator pressing keys wants the end state at once
        self.animation_level = "none"
        self.corpus_dir = corpus_dir
        self.annotator = annotator
        self.blank = blank
        self.scenes: SceneSource = scenes or WorldScenes(corpus_dir)
        self.scene_objects = scene_objects
        self.suggesters = suggesters  # None: the rules, plus the trained LPM when models/lpm.joblib exists
        self.session: AnnotationSession | None = None
        self.error: str | None = None
        self.filter_id = "all"
        self.order = order  # instruction order (ORDERS): the list, n/p and u follow it
        self._all_in_order: list[int] | None = None  # every instruction in `order` (for u), once computed
        self.rows: list[int] = []
        self._row_pos: dict[int, int] = {}
        self._static_cache: dict[str, str] = {}
        self.current: int | None = None  # index into session.instructions
        self.address = "/"
        self.space = "perceptual"
        self.source = 0
        self.symbol_query = ""
        self._task_scene: str | None = None
        self._shown_scene: str | None = None
        self.last_message = ""
        self.timings: dict[str, float] = {}
        self._confidence_ready = False
        self._names: dict[str, list[str]] = {"perceptual": [], "task": []}
        self._highlight: dict[str, str | None] = {}
        self._frozen = False  # see _open_session
        self.exit_message: str | None = None  # said on stderr after the app ends (unsaved edits left behind)
        self._resume_saved: tuple[str, str, str] | None = None
        self._too_small = False
        self._shown_at_open: int | None = None
        self._signals: list[int] = []  # the signals whose handlers are ours (see _catch_signals)
        self._scene_rows = 0  # objects in the table: the scene panel grows to show them all when there is room

    # -- layout ------------------------------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        with Horizontal(id="top"):
            yield Static("", id="title")
            yield Static("", id="progress")
        with Horizontal(id="main"):
            with Vertical(id="left"):
                yield Static("", id="filter-label")
                yield InstructionList(self._prompt, id="instructions")
            with Vertical(id="middle"):
                yield Static("", id="text")
                yield PhraseTree("", id="tree")
                yield Static("", id="suggestion")
                with VerticalScroll(id="problems-box"):
                    yield Static("", id="problems")
            with Vertical(id="right"):
                yield SymbolFilter(placeholder="/ filter · Enter toggles · Esc back", id="symfilter")
                # one list under two tabs: switching swaps its rows (no relayout, no focus change)
                yield Tabs(Tab("Γ^P perceptual", id="tab-perceptual"), Tab("Γ^S task", id="tab-task"), id="tabs")
                yield SymbolList("perceptual", id="symbols")
        with Horizontal(id="scene"):
            yield Static("", id="picture")
            yield ObjectTable(id="objects", cursor_type="none", zebra_stripes=True)
        yield Static("", id="status")
        yield Static("", id="too-small")
        yield KeyFooter()

    def on_mount(self) -> None:
        table = self.query_one("#objects", DataTable)
        table.can_focus = False
        for label, width in zip(OBJECT_COLUMNS, OBJECT_WIDTHS, strict=True):
            table.add_column(label, width=width)
        self.query_one("#tree", Tree).show_root = True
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
        self.query_one("#title", Static).update(
            Text.assemble(("lpmtool annotate ", "bold"), f"{opened.corpus_dir} · annotator ",
                          (opened.annotator, "bold"), f" · others: {', '.join(opened.others) or 'none'}"))
        notes = [opened.repaired] if opened.repaired else []
        notes += opened.warnings + s.orphans[:3]
        if notes:
            self.notify("\n".join(notes), title="annotator file", severity="warning", timeout=8)
        self._build_perceptual_list()
        # a new annotator in uncertainty order starts at the least confident instruction, once it is known
        self.apply_filter("all", first=self.order != "corpus" and s.resume_point() is None)
        self.query_one("#tabs", Tabs).can_focus = False
        self.set_focus(self.query_one("#symbols", SymbolList))
        self._catch_signals()
        resumed = self._resume()
        self._shown_at_open = self.current
        self._set_message(f"{resumed}F1 or ? shows the keys")
        self.set_interval(RESUME_EVERY_S, self._save_resume_point)
        self._check_size(self.size.width, self.size.height)

    def _resume(self) -> str:
        """Reopen where this annotator left: instruction, node and tab (``annotators/<name>.resume.json``)."""
        point = self.session.resume_point()
        if point is None:
            return "ready: "
        idx, address, space = point
        self._goto(idx)
        if address != self.address:
            self.address = address
            self._move_tree_cursor(address)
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
    def on_resize(self, event: events.Resize) -> None:
        self._check_size(event.size.width, event.size.height)

    def _check_size(self, width: int, height: int) -> None:
        """Below `MIN_SIZE`, one message says how big the terminal must be; above it the scene panel grows with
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
        except NoMatches:
            return
        # the table's rows and header and the panel's border; at least the picture's height
        wanted = max(SCENE_HEIGHT[0], min(SCENE_HEIGHT[1], self._scene_rows + 2))
        lines = max(SCENE_HEIGHT[0], min(wanted, height - 25))  # the rest: the tree of an 11-node parse
        if scene.styles.height is None or scene.styles.height.value != lines:
            scene.styles.height = lines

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
    def _prompt(self, idx: int) -> Text:
        s = self.session
        inst = s.instructions[idx]
        mark = "✓" if s.is_reviewed(inst.id) else ("✎" if s.touched(inst.id) else "·")
        style = "green" if mark == "✓" else ("yellow" if mark == "✎" else "")
        text = Text.assemble((mark, style), f" {inst.id}  ", (inst.text, "dim" if mark == "✓" else ""))
        text.no_wrap, text.overflow = True, "ellipsis"
        return text

    def apply_filter(self, filter_id: str, *, first: bool = False) -> None:
        """Show the instructions `filter_id` keeps, in the app's order, staying on the current one if it is
        among them (`first`: on the first row)."""
        s = self.session
        order = self.order
        needs_confidence = filter_id == "lowconf" or order == "uncertainty"
        computing = needs_confidence and s.has_confidence() and not self._confidence_ready
        if computing:
            # the model infers every distinct text once (~50 ms each): in a thread, the keys stay live
            self._compute_confidence(first)
            if filter_id == "lowconf" or self.rows:  # what is shown stays until the confidences are in
                self.filter_id = filter_id  # (so that f meanwhile cycles on from here, and this is what is shown)
                self._put("#filter-label", Text("list: computing model confidence …", style="yellow"))
                return
            order = "corpus"  # opening: nothing shown yet, so corpus order meanwhile
        self.filter_id = filter_id
        self.rows = s.ordered(s.matching(filter_id), order)
        self._row_pos = {idx: pos for pos, idx in enumerate(self.rows)}
        olist = self.query_one("#instructions", InstructionList)
        label = Text.assemble("list: ", (FILTERS[filter_id], "bold"), f" ({len(self.rows)})  f/F8 changes")
        if needs_confidence and not s.has_confidence():
            label.append("\nno trained model: no confidences" + (", corpus order" if self.order != "corpus"
                                                                   else ""), style="yellow")
        elif computing:
            label.append("\norder: computing model confidence …", style="yellow")
        elif self.order != "corpus":
            label.append("\norder: ")
            label.append(ORDERS[self.order].replace("least model confidence", "least confident"), style="bold")
            label.append(" · O")
        label.no_wrap, label.overflow = True, "ellipsis"
        self._put("#filter-label", label)
        if self.rows:
            pos = 0 if first else self._row_pos.get(self.current, 0)
            olist.set_rows(self.rows, pos)
            self.show_instruction(self.rows[pos])
        else:
            olist.set_rows([])
            self._set_message(f"no instruction matches the filter '{FILTERS[filter_id]}'")
        self._update_progress()

    @on(InstructionList.Highlighted)
    def _instruction_highlighted(self, event: InstructionList.Highlighted) -> None:
        if 0 <= event.position < len(self.rows) and self.rows[event.position] != self.current:
            self.show_instruction(self.rows[event.position])

    def _goto(self, idx: int) -> None:
        if idx not in self._row_pos:
            self.apply_filter("all") if self.filter_id != "all" else None
        self.query_one("#instructions", InstructionList).move_to(self._row_pos[idx], notify=False)
        self.show_instruction(idx)

    def _refresh_prompt(self, idx: int) -> None:
        if idx in self._row_pos:
            self.query_one("#instructions", InstructionList).refresh_row(self._row_pos[idx])

    def _update_progress(self) -> None:
        done, total = self.session.progress()
        self._put("#progress", Text(f"{done}/{total} reviewed", style="bold"))

    # -- one instruction --------------------------------------------------------------------------------------
    @property
    def iid(self) -> str:
        return self.session.instructions[self.current].id

    def show_instruction(self, idx: int, address: str | None = None) -> None:
        s = self.session
        self.current = idx
        inst = s.instructions[idx]
        self.address = address if address in inst.phrases.addresses() else "/"
        state = "reviewed" if s.is_reviewed(inst.id) else "not reviewed"
        self._put("#text", Text.assemble(
            (inst.id, "bold"), f" · scene {inst.scene} · {state}\n", (f"“{inst.text}”", "bold cyan")))
        tree = self.query_one("#tree", Tree)
        tree.reset(self._node_label(inst.phrases), data=inst.phrases.address)

        def add(node, phrase) -> None:
            for child in phrase.children:
                sub = node.add(self._node_label(child), data=child.address, expand=True)
                add(sub, child)

        add(tree.root, inst.phrases)
        tree.root.expand_all()
        self._move_tree_cursor(self.address)
        self._ensure_task_list(inst.scene)
        self._sync_node()
        self._show_scene(inst.scene)

    def _node_label(self, phrase) -> Text:
        s = self.session
        iid = self.iid
        gp = len(s.symbols(iid, "perceptual", phrase.address))
        gs = len(s.symbols(iid, "task", phrase.address))
        words = phrase.text
        # address and counts first: long phrases are cut at the column's edge
        return Text.assemble((phrase.type, "bold magenta"), " ", (phrase.address, "dim"), " ",
                             (f"P{gp}", "green" if gp else "dim"), " ", (f"S{gs}", "green" if gs else "dim"),
                             f" “{words}”")

    def _relabel_tree(self) -> None:
        inst = self.session.instructions[self.current]

        def walk(node) -> None:
            label = self._node_label(inst.phrases.find(node.data))
            if label.plain != node.label.plain:  # only the counts change: repaint only those lines
                node.set_label(label)
            for child in node.children:
                walk(child)

        walk(self.query_one("#tree", Tree).root)

    def _move_tree_cursor(self, address: str) -> None:
        tree = self.query_one("#tree", Tree)
        for line in range(tree.last_line + 1):
            node = tree.get_node_at_line(line)
            if node is not None and node.data == address:
                tree.move_cursor(node)
                return

    @on(Tree.NodeHighlighted, "#tree")
    def _node_highlighted(self, event: Tree.NodeHighlighted) -> None:
        if event.node.data is not None and event.node.data != self.address:
            self.address = event.node.data
            self._sync_node()

    # -- symbol lists -----------------------------------------------------------------------------------------
    def _matches(self, name: str) -> bool:
        return all(term in name for term in self.symbol_query.split())

    def _filtered(self, names: Sequence[str]) -> list[str]:
        """The names the filter keeps, an exact match first (``relation:near`` before ``relation:nearest``),
        then the names that start with the query, then the rest, each in space order."""
        if not self.symbol_query:
            return list(names)
        query = self.symbol_query
        kept = [n for n in names if self._matches(n)]
        return sorted(kept, key=lambda n: 0 if n == query or n.split(":", 1)[-1] == query else
                      (1 if n.startswith(query) or n.split(":", 1)[-1].startswith(query) else 2))

    def _build_perceptual_list(self) -> None:
        from lpmtool.symbols import symbol_names

        self._names["perceptual"] = self._filtered(symbol_names())
        self._show_list("perceptual")

    def _task_names(self, scene: str) -> list[str] | None:
        from lpmtool.symbols import task_space

        ids = self.session.object_ids(scene)
        return None if ids is None else task_space(sorted(ids, key=_natural))

    def _ensure_task_list(self, scene: str, force: bool = False) -> None:
        if scene == self._task_scene and not force:
            return
        self._task_scene = scene
        names = self._task_names(scene)
        self._names["task"] = self._filtered(names or [])
        self._show_list("task")

    def _show_list(self, space: str) -> None:
        """Put `space`'s symbols in the list if that is the tab shown (else they wait for the tab switch)."""
        if space != self.space:
            return
        lst = self._active_list()
        if lst.space != space:  # a tab switch: keep where each tab's highlight was
            self._highlight[lst.space] = lst.highlighted_symbol()
            lst.space = space
            lst.names = []
            lst.highlighted = None
            lst.show_names(self._names[space], set(self._checked(space)))
            keep = self._highlight.get(space)
            if keep in lst.names:
                lst.action_cursor(lst.names.index(keep))
        else:
            lst.show_names(self._names[space], set(self._checked(space)))

    def _checked(self, space: str) -> tuple[str, ...]:
        if self.current is None:
            return ()
        return self.session.symbols(self.iid, space, self.address)

    def _sync_node(self) -> None:
        """Set both lists' checkmarks, the suggestion line and the problems from the session."""
        if self.current is None:
            return
        s = self.session
        self._active_list().set_checked(set(self._checked(self.space)))
        sug_name = s.suggesters[self.source].name
        sug = s.suggestion(self.iid, self.space, self.source)
        now = self._checked(self.space)
        tab = "Γ^P" if self.space == "perceptual" else "Γ^S"
        line = Text.assemble((f"{tab} on {self.address}: ", "dim"), (", ".join(now) or "∅", "bold"), "\n",
                             (f"suggested ({sug_name}): ", "dim"))
        if sug is None:
            line.append("none for this space")
        elif set(sug.get(self.address, ())) == set(now):
            line.append("the same", style="green")
        else:
            line.append(", ".join(sug.get(self.address, ())) or "∅", style="yellow")
            line.append("  (a accepts)", style="dim")
        self._put("#suggestion", line)
        problems = s.problems(self.iid)
        content = Text("⚠ " + "\n⚠ ".join(problems), style="bold red") if problems else Text("")
        if self._static_cache.get("#problems") != content.markup:  # a scrolled box: its height follows the text
            self._static_cache["#problems"] = content.markup
            self.query_one("#problems", Static).update(content)

    @on(Tabs.TabActivated, "#tabs")
    def _tab_activated(self, event: Tabs.TabActivated) -> None:
        space = "task" if event.tab.id == "tab-task" else "perceptual"
        try:
            active = self.query_one("#tabs", Tabs).active
        except NoMatches:  # arrived after the annotation screen was gone
            return
        # a click on the tab (the key switches at once, below); an event left over from a switch that a later
        # key (or the resume) already undid is stale and ignored, or two quick `t` would end on the wrong tab
        if space != self.space and event.tab.id == active:
            self._switch_to(space)

    def _switch_to(self, space: str) -> None:
        self.space = space
        self.query_one("#tabs", Tabs).active = f"tab-{space}"
        self._show_list(space)
        self._sync_node()

    def _active_list(self) -> SymbolList:
        return self.query_one("#symbols", SymbolList)

    @on(SymbolList.ToggleRequested)
    def _toggle_requested(self, event: SymbolList.ToggleRequested) -> None:
        self._edit(lambda s: s.toggle(self.iid, event.symbol_list.space, self.address, event.symbol))

    @on(SymbolFilter.Changed, "#symfilter")
    def _filter_changed(self, event: SymbolFilter.Changed) -> None:
        """Every change of the filter puts the highlight on its first match (the exact match when there is
        one): a highlight left on the previous filter's symbol made Enter toggle a symbol the annotator did not
        mean."""
        self.symbol_query = event.value.strip()
        self._highlight.clear()
        self._active_list().highlighted = None
        self._build_perceptual_list()
        if self._task_scene is not None:
            self._ensure_task_list(self._task_scene, force=True)
        lst = self._active_list()
        if lst.names and lst.highlighted != 0:
            lst.highlighted = 0
            lst.scroll_to(y=0, animate=False)
            lst.refresh()

    @on(SymbolFilter.Leave)
    def _filter_leave(self) -> None:
        self.set_focus(self._active_list())  # at once: keys already queued must reach the new focus

    @on(SymbolFilter.Move)
    def _filter_move(self, event: SymbolFilter.Move) -> None:
        lst = self._active_list()
        (lst.action_cursor_up if event.delta < 0 else lst.action_cursor_down)()

    @on(SymbolFilter.ToggleHighlighted)
    def _filter_toggle(self) -> None:
        self.action_toggle_symbol()

    # -- editing ----------------------------------------------------------------------------------------------
    def _edit(self, fn: Callable[[AnnotationSession], Edit | None]) -> None:
        if self.session is None or self.current is None:
            return
        try:
            edit = fn(self.session)
        except BadInput as exc:
            self.notify(str(exc), title="refused", severity="error")
            self._set_message(f"refused: {exc}")
            self._sync_node()
            return
        if edit is None:
            self._set_message("nothing to undo/redo")
            return
        touched = {c.instruction for c in edit.changes}
        target = edit.changes[0]
        for iid in touched:
            self._refresh_prompt(self.session.index[iid])
        if target.instruction != self.iid:
            self._goto(self.session.index[target.instruction])
        if target.address is not None and target.address != self.address:
            self.address = target.address
            self._move_tree_cursor(target.address)
        self._relabel_tree()
        self._sync_node()
        self._update_progress()
        self._update_text_state()
        self._set_message(edit.description)

    def _update_text_state(self) -> None:
        inst = self.session.instructions[self.current]
        state = "reviewed" if self.session.is_reviewed(inst.id) else "not reviewed"
        self._put("#text", Text.assemble(
            (inst.id, "bold"), f" · scene {inst.scene} · {state}\n", (f"“{inst.text}”", "bold cyan")))

    def _put(self, selector: str, content: Text | str) -> None:
        """Update a fixed-size Static without a layout pass, and only when its content changed: a relayout
        repaints the whole screen, which is most of a keystroke's cost."""
        key = content.markup if isinstance(content, Text) else str(content)
        if self._static_cache.get(selector) == key:
            return
        self._static_cache[selector] = key
        self.query_one(selector, Static).update(content, layout=False)

    def _set_message(self, message: str) -> None:
        self.last_message = message
        st = self.session.status if self.session else None
        text = Text()
        if st is not None:
            if st.saved:
                text.append("● saved", style="bold green")
                if st.last_saved:
                    text.append(f" {st.last_saved}", style="green")
                text.append(f" → {self.session.log_path} ({st.records_written} this session)", style="dim")
            else:
                text.append(f"○ UNSAVED: {st.error}", style="bold red")
        text.append(f"  │ {message}")
        self._put("#status", text)

    # -- actions (see keys.py) ---------------------------------------------------------------------------------
    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        """Annotation keys act on the main screen only: not under the help or error screen (whose own keys
        close them), and not before a corpus is open."""
        if action in ("quit", "help"):
            return True
        if self.session is None or isinstance(self.screen, (HelpScreen, ErrorScreen, ConfirmQuitScreen)):
            return False
        return not self._too_small

    def action_next_instruction(self) -> None:
        self._step_instruction(1)

    def action_prev_instruction(self) -> None:
        self._step_instruction(-1)

    def _step_instruction(self, delta: int) -> None:
        if not self.rows or self.current is None:
            return
        pos = self._row_pos.get(self.current, 0)
        pos = max(0, min(len(self.rows) - 1, pos + delta))
        self.query_one("#instructions", InstructionList).move_to(pos, notify=False)
        if self.rows[pos] != self.current:
            self.show_instruction(self.rows[pos])

    def action_next_node(self) -> None:
        self._step_node(1)

    def action_prev_node(self) -> None:
        self._step_node(-1)

    def _step_node(self, delta: int) -> None:
        if self.current is None:
            return
        addrs = self.session.addresses(self.iid)
        pos = addrs.index(self.address) if self.address in addrs else 0
        pos = max(0, min(len(addrs) - 1, pos + delta))
        if addrs[pos] != self.address:
            self.address = addrs[pos]
            self._move_tree_cursor(self.address)
            self._sync_node()

    def action_toggle_symbol(self) -> None:
        lst = self._active_list()
        sym = lst.highlighted_symbol()
        if sym is None:
            self._set_message("no symbol highlighted (the filter matches nothing?)")
            return
        self._edit(lambda s: s.toggle(self.iid, self.space, self.address, sym))

    def action_accept_node(self) -> None:
        self._edit(lambda s: s.accept_node(self.iid, self.space, self.address, self.source))

    def action_accept_instruction(self) -> None:
        self._edit(lambda s: s.accept_instruction(self.iid, self.source))

    def action_clear_node(self) -> None:
        self._edit(lambda s: s.clear_node(self.iid, self.space, self.address))

    def action_clear_instruction(self) -> None:
        self._edit(lambda s: s.clear_instruction(self.iid))

    def action_carry_up(self) -> None:
        self._edit(lambda s: s.carry_up(self.iid, self.space, self.address))

    def action_pick_objects(self) -> None:
        """Focus the object table: ↑/↓ move, Space/Enter toggle ``object:<id>`` on the node (Γ^S), Esc back."""
        table = self.query_one("#objects", ObjectTable)
        if not table.row_count:
            self._set_message("no objects for this scene (yet)")
            return
        if self.space != "task":
            self._switch_to("task")
        table.cursor_type = "row"
        table.can_focus = True
        self.set_focus(table)
        self._set_message("object table: ↑/↓ or the object's number, Space/Enter toggles object:<id>, p "
                          "constraint:pick(<id>); j/k change the node; Esc back")

    @on(ObjectTable.Toggle)
    def _object_toggle(self, event: ObjectTable.Toggle) -> None:
        if self.space != "task":
            self._switch_to("task")
        self._edit(lambda s: s.toggle(self.iid, "task", self.address, event.symbol))

    @on(ObjectTable.Leave)
    def _object_leave(self) -> None:
        table = self.query_one("#objects", ObjectTable)
        table.cursor_type = "none"
        table.can_focus = False
        self.set_focus(self._active_list())

    def action_mark_reviewed(self) -> None:
        self._edit(lambda s: s.mark_reviewed(self.iid))

    def action_undo(self) -> None:
        self._edit(lambda s: s.undo())

    def action_redo(self) -> None:
        self._edit(lambda s: s.redo())

    def action_next_unreviewed(self) -> None:
        if self.session is None or self.current is None:
            return
        if self.order != "corpus" and self._all_in_order is None:
            self._all_in_order = self.session.ordered(range(len(self.session)), self.order)
        nxt = self.session.next_unreviewed(self.current, self._all_in_order)
        if nxt is None:
            self._set_message("every instruction is reviewed")
            return
        self._goto(nxt)

    def action_focus_filter(self) -> None:
        self.set_focus(self.query_one("#symfilter", SymbolFilter))  # at once, not after queued keys
        self._set_message("filter box: Enter toggles, ↑/↓ move, Esc back; PgUp/PgDn, Ctrl+↑/↓, F2–F9, "
                          "Ctrl+Z/Y work here too")

    def action_switch_tab(self) -> None:
        self._switch_to("task" if self.space == "perceptual" else "perceptual")

    def action_cycle_filter(self) -> None:
        if self.session is None:
            return
        nxt = FILTER_ORDER[(FILTER_ORDER.index(self.filter_id) + 1) % len(FILTER_ORDER)]
        self.apply_filter(nxt)

    def action_cycle_order(self) -> None:
        """Switch the instruction order (`ORDERS`: corpus order, least model confidence first)."""
        if self.session is None:
            return
        names = tuple(ORDERS)
        self.order = names[(names.index(self.order) + 1) % len(names)]
        self._all_in_order = None
        self.apply_filter(self.filter_id)
        if self.order == "corpus" or self._confidence_ready or not self.session.has_confidence():
            self._set_message(f"instruction order: {ORDERS[self.order]}")

    def action_cycle_source(self) -> None:
        if self.session is None:
            return
        self.source = (self.source + 1) % len(self.session.suggesters)
        self._sync_node()
        self._set_message(f"suggestions from: {self.session.suggesters[self.source].name}")

    def action_help(self) -> None:
        if isinstance(self.screen, HelpScreen):
            self.screen.dismiss(None)  # F1 is a priority key: it reaches the app first, so it also closes help
        elif not isinstance(self.screen, ErrorScreen):
            self.push_screen(HelpScreen())

    async def action_quit(self) -> None:
        """Quit; with edits that are not on disk (a failed save), retry once and then ask (`ConfirmQuitScreen`)
        instead of dropping them."""
        if isinstance(self.screen, ConfirmQuitScreen):
            return  # the question is on screen: it has its own keys
        s = self.session
        if s is not None and s.pending and not s.flush():
            self.push_screen(ConfirmQuitScreen(s.pending, s.status.error), self._quit_answer)
            return
        self._leave(2 if self.error else 0)

    def _quit_answer(self, answer: str | None) -> None:
        s = self.session
        if answer == "saved":
            self._leave(0)
        elif answer == "discard":
            self.exit_message = (f"quit with {s.pending} unsaved edit(s) left out of {s.log_path} "
                                 f"({s.status.error})")
            self._leave(1)
        else:
            self._set_message(f"{s.pending} edit(s) still unsaved: they are retried on the next edit, or press q")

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
    def _show_scene(self, scene: str) -> None:
        if scene == self._shown_scene:
            return
        self._shown_scene = scene
        self.query_one("#picture", Static).update(Text(f"rendering scene {scene} …", style="dim"))
        self.query_one("#objects", DataTable).clear()
        # after the screen is painted: the render (PyBullet, in a thread) must not delay the first frame
        self.call_after_refresh(self._load_scene, scene)

    @work(thread=True, exclusive=True, group="confidence")
    def _compute_confidence(self, first: bool = False) -> None:
        self.session.matching("lowconf")  # fills the suggester's per-text cache
        self._confidence_ready = True
        self.call_from_thread(self._confidence_computed, first)

    def _confidence_computed(self, first: bool = False) -> None:
        try:
            self.query_one("#instructions", InstructionList)
        except NoMatches:  # computed after the app left the annotation screen
            return
        # (to the first row only if the annotator has not moved meanwhile)
        self.apply_filter(self.filter_id, first=first and self.current == self._shown_at_open)
        if self.order != "corpus":
            self._set_message(f"instruction order: {ORDERS[self.order]}")

    @work(thread=True, exclusive=True, group="scene")
    def _load_scene(self, scene: str) -> None:
        try:
            objects = self.scenes.objects(scene)
            picture = self.scenes.picture(scene, *PICTURE_SIZE)
            error = None
        except Exception as exc:  # a scene that cannot be rendered must not take the annotation down
            objects, picture, error = [], None, f"{type(exc).__name__}: {exc}"
        self.call_from_thread(self._scene_loaded, scene, objects, picture, error)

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

    def _scene_loaded(self, scene: str, objects: list, picture: list | None, error: str | None) -> None:
        if scene != self._shown_scene:
            return
        try:
            pic = self.query_one("#picture", Static)
        except NoMatches:  # the render finished after the app left the annotation screen (quit, error screen)
            return
        if picture:
            pic.update(Text("\n").join(picture))
        else:
            pic.update(Text(f"scene {scene}: " + (f"no picture ({error})" if error else "no picture"), style="dim"))
        table = self.query_one("#objects", DataTable)
        table.clear()
        for obj in objects:
            table.add_row(*obj.row(), key=obj.id)
        if len(objects) != self._scene_rows:
            self._scene_rows = len(objects)
            self._check_size(self.size.width, self.size.height)
        if self._task_names(scene) is None and objects:
            self._task_scene = None
        if self.current is not None and self.session.instructions[self.current].scene == scene:
            self._ensure_task_list(scene)
            self._sync_node()


def create_app(corpus_dir: str | Path | None = None, annotator: str | None = None, **kwargs: Any) -> AnnotateApp:
    """The app as ``lpmtool annotate`` runs it (tests pass `scenes=` / `scene_objects=` fixtures)."""
    return AnnotateApp(corpus_dir, annotator, **kwargs)
