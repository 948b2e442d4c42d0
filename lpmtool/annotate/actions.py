"""The app's key actions (`lpmtool.annotate.keys` binds them): a mixin of `lpmtool.annotate.app.AnnotateApp`, which
holds the state they read (session, current instruction, node, space, suggestion source) and the panes they act on."""

from __future__ import annotations

from lpmtool.annotate.panes import InstructionsPane, ScenePane, SuggestionPane, TreePane
from lpmtool.annotate.screens import ConfirmQuitScreen, ErrorScreen, HelpScreen
from lpmtool.annotate.widgets import SymbolFilter
from lpmtool.annotate_core.session import FILTERS, ORDERS

FILTER_ORDER = tuple(FILTERS)


class KeyActions:
    """``action_<name>`` for every key of `lpmtool.annotate.keys.KEYS`, and who may use them when."""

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
        self.query_one(InstructionsPane).move_to(pos)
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
            self.query_one(TreePane).move_cursor(self.address)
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
        table = self.query_one(ScenePane).table
        if not table.row_count:
            self._set_message("no objects for this scene (yet)")
            return
        if self.space != "task":
            self._switch_to("task")
        table.cursor_type = "row"  # at once: the digits typed next must find the cursor
        self.set_focus(table)
        self._scene_entered()

    def action_accept_difference(self) -> None:
        if not self.query_one(SuggestionPane).decide(True):
            self._set_message("no difference from the suggestion to accept on this node")

    def action_reject_difference(self) -> None:
        if not self.query_one(SuggestionPane).decide(False):
            self._set_message("no difference from the suggestion to reject on this node")

    def action_focus_pane(self, delta: int) -> None:
        """Tab / Shift+Tab: the focus to the next / previous pane (`AnnotateApp.panes`; the footer says which)."""
        pane = self.focused_pane()
        panes = self.panes()
        target = self._next_pane(pane, delta) if pane is not None else panes[0]
        widget = target.focus_target()
        if isinstance(target, ScenePane):
            target.table.cursor_type = "row"
            self.set_focus(widget)
            self._scene_entered()
        elif widget is not None:
            self.set_focus(widget)
            self._set_message(f"focus: {target.label}")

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
