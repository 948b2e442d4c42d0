"""The annotation app: a Textual view over `lpmtool.annotate_core.AnnotationSession`.

Five titled panes (`lpmtool.annotate.panes`), in their Tab order: 1 the instruction list (progress and list filter
above it), 2 the instruction's parse tree (one node per phrase: type, address, how many Γ^P / Γ^S symbols it holds,
words), 3 the suggestion for the selected node as a difference (symbols to add, to remove, each accepted or
rejected alone), 4 the node's Γ^P and Γ^S as two tabs of one checkable symbol list under a type-to-filter box (the
node's symbols first), 5 the scene's picture with object ids and its object table. The pane holding the focus has
a lit border and title; the footer says where Tab goes. Every edit goes through the session, which saves it at
once; the status line says so, about the instruction shown.

The app routes the panes' messages to the session and back; the keys are `lpmtool.annotate.actions`, opening,
resuming, signals and closing `lpmtool.annotate.lifecycle`. `create_app` is the one factory: ``lpmtool annotate``
and the tests both use it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from rich.text import Text
from textual import on, work
from textual.app import App, ComposeResult
from textual.containers import Horizontal, Vertical
from textual.css.query import NoMatches
from textual.widgets import Static

from lpmtool.annotate.actions import KeyActions
from lpmtool.annotate.footer import KeyFooter
from lpmtool.annotate.keys import bindings
from lpmtool.annotate.lifecycle import Lifecycle
from lpmtool.annotate.panes import (
    InstructionsPane,
    Pane,
    ScenePane,
    SuggestionPane,
    SymbolsPane,
    TreePane,
    natural,
    put,
)
from lpmtool.annotate.widgets import ObjectTable, SymbolList
from lpmtool.annotate_core.scene import SceneSource, WorldScenes
from lpmtool.annotate_core.session import FILTERS, ORDERS, AnnotationSession, Edit, Suggester
from lpmtool.errors import BadInput


class AnnotateApp(Lifecycle, KeyActions, App[int]):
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
        self.review = None  # the session's SuggestionReview (per-symbol accept / reject), once open
        self.error: str | None = None
        self.filter_id = "all"
        self.order = order  # instruction order (ORDERS): the list, n/p and u follow it
        self._all_in_order: list[int] | None = None  # every instruction in `order` (for u), once computed
        self.rows: list[int] = []
        self._row_pos: dict[int, int] = {}
        self.current: int | None = None  # index into session.instructions
        self.address = "/"
        self.space = "perceptual"
        self.source = 0
        self.last_message = ""
        self.timings: dict[str, float] = {}
        self._confidence_ready = False
        self._frozen = False  # see Lifecycle._open_session
        self.exit_message: str | None = None  # said on stderr after the app ends (unsaved edits left behind)
        self._resume_saved: tuple[str, str, str] | None = None
        self._too_small = False
        self._shown_at_open: int | None = None
        self._signals: list[int] = []  # the signals whose handlers are ours (see Lifecycle._catch_signals)
        self._scene_rows = 0  # objects in the table: the scene pane grows to show them all when there is room

    # -- layout ------------------------------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        with Horizontal(id="top"):
            yield Static("", id="title")
            yield Static("", id="progress")
        with Horizontal(id="main"):
            yield InstructionsPane(id="left")
            with Vertical(id="middle"):
                yield TreePane(id="tree-pane")
                yield SuggestionPane(id="suggestion-pane")
            yield SymbolsPane(id="right")
        yield ScenePane(self.scenes, id="scene")
        yield Static("", id="status")
        yield Static("", id="too-small")
        yield KeyFooter()

    def panes(self) -> list[Pane]:
        """The panes in their Tab order (looked up once: the footer asks on every key)."""
        if not getattr(self, "_panes", None):
            self._panes = sorted(self.screen_stack[0].query(Pane), key=lambda p: p.NUMBER) if self.screen_stack else []
        return self._panes

    def focused_pane(self) -> Pane | None:
        return next((p for p in self.panes() if p.has_focus_within), None)

    def tab_hint(self) -> tuple[str, str] | None:
        """Where Tab takes the focus, for the footer: ``Tab ▸ 4 Symbols``."""
        pane = self.focused_pane()
        if pane is None:
            return None
        return ("Tab", f"▸ {self._next_pane(pane, 1).label}")

    def _next_pane(self, pane: Pane, delta: int) -> Pane:
        panes = self.panes()
        at = panes.index(pane)
        for step in range(1, len(panes) + 1):
            nxt = panes[(at + delta * step) % len(panes)]
            if not isinstance(nxt, ScenePane) or nxt.table.row_count:  # an empty table takes no focus
                return nxt
        return pane

    # -- instruction list -------------------------------------------------------------------------------------
    def apply_filter(self, filter_id: str, *, first: bool = False) -> None:
        """Show the instructions `filter_id` keeps, in the app's order, staying on the current one if it is
        among them (`first`: on the first row)."""
        s = self.session
        order = self.order
        needs_confidence = filter_id == "lowconf" or order == "uncertainty"
        computing = needs_confidence and s.has_confidence() and not self._confidence_ready
        pane = self.query_one(InstructionsPane)
        if computing:
            # the model infers every distinct text once (~50 ms each): in a thread, the keys stay live
            self._compute_confidence(first)
            if filter_id == "lowconf" or self.rows:  # what is shown stays until the confidences are in
                self.filter_id = filter_id  # (so that f meanwhile cycles on from here, and this is what is shown)
                pane.set_label(Text("list: computing model confidence …", style="yellow"))
                return
            order = "corpus"  # opening: nothing shown yet, so corpus order meanwhile
        self.filter_id = filter_id
        self.rows = s.ordered(s.matching(filter_id), order)
        self._row_pos = {idx: pos for pos, idx in enumerate(self.rows)}
        pane.show_label(filter_id, len(self.rows), self.order, has_confidence=s.has_confidence(),
                        computing=computing)
        if self.rows:
            pos = 0 if first else self._row_pos.get(self.current, 0)
            pane.show_rows(self.rows, pos)
            self.show_instruction(self.rows[pos])
        else:
            pane.show_rows([])
            self._set_message(f"no instruction matches the filter '{FILTERS[filter_id]}'")
        self._update_progress()

    @work(thread=True, exclusive=True, group="confidence")
    def _compute_confidence(self, first: bool = False) -> None:
        self.session.matching("lowconf")  # fills the suggester's per-text cache
        self._confidence_ready = True
        self.call_from_thread(self._confidence_computed, first)

    def _confidence_computed(self, first: bool = False) -> None:
        try:
            self.query_one(InstructionsPane)
        except NoMatches:  # computed after the app left the annotation screen
            return
        # (to the first row only if the annotator has not moved meanwhile)
        self.apply_filter(self.filter_id, first=first and self.current == self._shown_at_open)
        if self.order != "corpus":
            self._set_message(f"instruction order: {ORDERS[self.order]}")

    @on(InstructionsPane.Chosen)
    def _instruction_chosen(self, event: InstructionsPane.Chosen) -> None:
        if 0 <= event.position < len(self.rows) and self.rows[event.position] != self.current:
            self.show_instruction(self.rows[event.position])

    def _goto(self, idx: int) -> None:
        if idx not in self._row_pos and self.filter_id != "all":
            self.apply_filter("all")
        self.query_one(InstructionsPane).move_to(self._row_pos[idx])
        self.show_instruction(idx)

    def _refresh_prompt(self, idx: int) -> None:
        if idx in self._row_pos:
            self.query_one(InstructionsPane).refresh_row(self._row_pos[idx])

    def _update_progress(self) -> None:
        done, total = self.session.progress()
        self._put("#progress", Text(f"{done}/{total} reviewed", style="bold"))

    # -- one instruction, one node ----------------------------------------------------------------------------
    @property
    def iid(self) -> str:
        return self.session.instructions[self.current].id

    def show_instruction(self, idx: int, address: str | None = None) -> None:
        s = self.session
        changed = idx != self.current
        self.current = idx
        inst = s.instructions[idx]
        self.address = address if address in inst.phrases.addresses() else "/"
        tree = self.query_one(TreePane)
        tree.show(inst, s.is_reviewed(inst.id))
        tree.move_cursor(self.address)
        self._ensure_task_space(inst.scene)
        self._sync_node()
        self.query_one(ScenePane).show(inst.scene)
        if changed:  # the status line speaks of the instruction shown, never of the one before
            self._set_message(self._summary())

    def _summary(self) -> str:
        s = self.session
        held = sum(1 for a in s.addresses(self.iid) if s.symbols(self.iid, "perceptual", a)
                   or s.symbols(self.iid, "task", a))
        state = "reviewed" if s.is_reviewed(self.iid) else ("edited, not reviewed" if s.touched(self.iid) else
                                                            "not edited yet")
        return f"{held} of {len(s.addresses(self.iid))} nodes hold symbols; {state}"

    def _ensure_task_space(self, scene: str) -> None:
        ids = self.session.object_ids(scene)
        self.query_one(SymbolsPane).set_task_space(scene, None if ids is None else sorted(ids, key=natural))

    @on(InstructionsPane.ToTree)
    def _to_tree(self) -> None:
        self.set_focus(self.query_one(TreePane).tree)

    @on(TreePane.ToSymbols)
    def _to_symbols(self) -> None:
        self.set_focus(self._active_list())

    @on(TreePane.NodeChosen)
    def _node_chosen(self, event: TreePane.NodeChosen) -> None:
        if event.address != self.address:
            self.address = event.address
            self._sync_node()

    def _checked(self, space: str) -> tuple[str, ...]:
        if self.current is None:
            return ()
        return self.session.symbols(self.iid, space, self.address)

    def _sync_node(self) -> None:
        """The node's symbols, the suggestion's difference and the problems, from the session."""
        if self.current is None:
            return
        s = self.session
        self.query_one(SymbolsPane).show_node((self.iid, self.address), self.space, self._checked(self.space))
        diffs = self.review.differences(self.iid, self.space, self.address, self.source)
        self.query_one(SuggestionPane).show(s.suggesters[self.source].name, diffs,
                                            self.review.rejected(self.iid, self.space, self.address, self.source))
        self.query_one(TreePane).show_problems(s.problems(self.iid))

    def _switch_to(self, space: str) -> None:
        self.space = space
        self._sync_node()

    @on(SymbolsPane.SpaceChosen)
    def _space_chosen(self, event: SymbolsPane.SpaceChosen) -> None:
        self._switch_to(event.space)

    def _active_list(self) -> SymbolList:
        return self.query_one("#symbols", SymbolList)

    # -- editing ----------------------------------------------------------------------------------------------
    @on(SymbolList.ToggleRequested)
    def _toggle_requested(self, event: SymbolList.ToggleRequested) -> None:
        self._edit(lambda s: s.toggle(self.iid, event.symbol_list.space, self.address, event.symbol))

    @on(SuggestionPane.Decided)
    def _difference_decided(self, event: SuggestionPane.Decided) -> None:
        if event.accept:
            self._edit(lambda s: self.review.accept(self.iid, self.space, self.address, event.difference,
                                                    self.source))
            return
        try:
            done = self.review.reject(self.iid, self.space, self.address, event.difference, self.source)
        except BadInput as exc:
            done = f"refused: {exc}"
        self._sync_node()
        self._set_message(done)

    @on(ObjectTable.Toggle)
    def _object_toggle(self, event: ObjectTable.Toggle) -> None:
        if self.space != "task":
            self._switch_to("task")
        self._edit(lambda s: s.toggle(self.iid, "task", self.address, event.symbol))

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
        target = edit.changes[0]
        for iid in {c.instruction for c in edit.changes}:
            self._refresh_prompt(self.session.index[iid])
        if target.instruction != self.iid:
            self._goto(self.session.index[target.instruction])
        tree = self.query_one(TreePane)
        if target.address is not None and target.address != self.address:
            self.address = target.address
            tree.move_cursor(target.address)
        inst = self.session.instructions[self.current]
        tree.relabel(inst)
        tree.show_state(inst, self.session.is_reviewed(inst.id))
        self._sync_node()
        self._update_progress()
        self._set_message(edit.description)

    def _put(self, selector: str, content: Text | str) -> None:
        put(self.query_one(selector, Static), content)

    def _set_message(self, message: str) -> None:
        """The status line: whether every edit is on disk, then what happened, about the instruction shown."""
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
        text.append("  │ ")
        if self.session is not None and self.current is not None:
            text.append(f"{self.iid}: ", style="bold")
        text.append(message)
        self._put("#status", text)

    # -- scene ------------------------------------------------------------------------------------------------
    @on(ScenePane.Loaded)
    def _scene_loaded(self, event: ScenePane.Loaded) -> None:
        self.query_one(KeyFooter).recompute()  # Tab may go to the table now
        if event.count != self._scene_rows:
            self._scene_rows = event.count
            self._check_size(self.size.width, self.size.height)
        if self.current is not None and self.session.instructions[self.current].scene == event.scene:
            self._ensure_task_space(event.scene)
            self._sync_node()

    @on(ScenePane.Entered)
    def _scene_entered(self) -> None:
        """The object table took the focus (Tab or `o`; `o` also shows the Γ^S tab, a toggle there does too)."""
        self._set_message("object table: ↑/↓ or the object's number, Space/Enter toggles object:<id>, p "
                          "constraint:pick(<id>); j/k change the node; Esc back")

    @on(ObjectTable.Leave)
    def _object_leave(self) -> None:
        self.set_focus(self._active_list())


def create_app(corpus_dir: str | Path | None = None, annotator: str | None = None, **kwargs: Any) -> AnnotateApp:
    """The app as ``lpmtool annotate`` runs it (tests pass `scenes=` / `scene_objects=` fixtures)."""
    return AnnotateApp(corpus_dir, annotator, **kwargs)
