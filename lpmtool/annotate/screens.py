"""The help screen (F1, ?) and the error screen shown instead of a traceback when the corpus cannot be opened."""

from __future__ import annotations

from rich.table import Table
from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.screen import ModalScreen, Screen
from textual.widgets import Footer, Static

from lpmtool.annotate.keys import KEYS, key_label


def keys_table() -> Table:
    table = Table(title="lpmtool annotate — keys", expand=True, show_lines=False)
    table.add_column("key", style="bold cyan", no_wrap=True)
    table.add_column("also (works in the filter box)", style="cyan", no_wrap=True)
    table.add_column("action", style="bold")
    table.add_column("what it does")
    for k in KEYS:
        table.add_row(key_label(k.key), key_label(k.alias), k.description, k.tooltip)
    table.add_row("Tab", "Shift+Tab", "Next pane", "The focus to the next (previous) pane, in the order of their "
                  "numbers: 1 Instructions, 2 Tree, 3 Suggestion, 4 Symbols, 5 Scene; the lit border is the "
                  "focus, the footer says where Tab goes")
    table.add_row("Enter", "", "Go on", "In 1 Instructions: to the parse tree; in 2 Tree: to the symbols")
    table.add_row("Space Enter / Del", "", "Accept / reject",
                  "In 3 Suggestion: accept / reject the highlighted difference (+ and - do it from anywhere)")
    table.add_row("P3 S2", "", "Node counts", "On a tree node: it holds 3 Γ^P and 2 Γ^S symbols")
    table.add_row("Esc", "", "Leave filter", "From the symbol filter box back to the symbol list")
    table.add_row("↑ ↓", "", "Move", "In the filter box: move the symbol highlight; Enter toggles it")
    table.add_row("0-9", "", "Object number", "In the object table (o): go to the object (1 5 within a second: o15)")
    table.add_row("Space Enter p", "", "Toggle object",
                  "In the object table: object:<id> (Space/Enter) or constraint:pick(<id>) (p) on the node")
    return table


def help_notes() -> str:
    """The help screen's notes; the size of Γ^P is counted from the symbol space the lists show (it said 124, the
    paper's space, while the list held the 160 of the full space)."""
    from lpmtool.symbols import symbol_names

    return (
        "Every edit is written to your annotator file at once (one fsynced line, whole or not at all); the status "
        "line says saved, or UNSAVED when the disk refused it (the edit is kept and retried; q asks before leaving "
        "it). Undo and redo are saved edits too. Reopening resumes at the same instruction, node and tab. The "
        "suggestion is the rule-based annotator's pre-annotation (gold), or the trained LPM when one exists (s "
        f"switches). Γ^P: the {len(symbol_names())} perceptual symbols; Γ^S: the task symbols of the scene's "
        "objects (ids as in the picture and the object table)."
    )


class HelpScreen(ModalScreen[None]):
    """Every key, from the same table the bindings are built from."""

    BINDINGS = [
        Binding("escape,q,f1,question_mark", "dismiss_help", "Close help", id="close-help",
                tooltip="Back to annotating"),
    ]
    DEFAULT_CSS = """
    HelpScreen { align: center middle; }
    HelpScreen > VerticalScroll { width: 110; height: 32; border: thick $accent; background: $surface; }
    """

    def compose(self) -> ComposeResult:
        with VerticalScroll():
            yield Static(keys_table(), id="help-keys")
            yield Static(Text(help_notes()), id="help-notes")
        yield Footer()

    def action_dismiss_help(self) -> None:
        self.dismiss(None)


class ErrorScreen(Screen[None]):
    """What is wrong with the corpus, as ``file:line: what is wrong``, and how to leave."""

    BINDINGS = [Binding("q,escape,ctrl+q,enter", "leave", "Quit", id="error-quit", tooltip="Quit lpmtool annotate")]
    DEFAULT_CSS = """
    ErrorScreen { align: center middle; }
    ErrorScreen > Static { width: 100; border: thick $error; padding: 1 2; }
    """

    def __init__(self, message: str) -> None:
        super().__init__()
        self.message = message

    def compose(self) -> ComposeResult:
        text = Text()
        text.append("Cannot open the corpus\n\n", style="bold red")
        text.append(self.message + "\n\n")
        text.append("Fix the file (or close the other lpmtool annotate) and start again. Press q to quit.",
                    style="dim")
        yield Static(text, id="error-message")
        yield Footer()

    def action_leave(self) -> None:
        self.app.exit(2, return_code=2)


class ConfirmQuitScreen(ModalScreen[str]):
    """Asked when q (or Ctrl+C) comes while edits are not on disk (the last save failed): retry, leave them
    (the app then exits with code 1 and says how many were lost), or go back to annotating."""

    BINDINGS = [
        Binding("r,enter", "answer('retry')", "Retry saving", id="confirm-retry", tooltip="Write the edits again"),
        Binding("d", "answer('discard')", "Quit, losing them", id="confirm-discard",
                tooltip="Quit without the unsaved edits (exit code 1)"),
        Binding("escape,q", "answer('stay')", "Back", id="confirm-stay", tooltip="Back to annotating"),
    ]
    DEFAULT_CSS = """
    ConfirmQuitScreen { align: center middle; }
    ConfirmQuitScreen > Static { width: 80; border: thick $error; padding: 1 2; background: $surface; }
    """

    def __init__(self, pending: int, error: str | None) -> None:
        super().__init__()
        self.pending = pending
        self.error = error

    def compose(self) -> ComposeResult:
        yield Static(self._text(), id="confirm-message")
        yield Footer()

    def _text(self) -> Text:
        text = Text()
        text.append(f"{self.pending} edit(s) are not saved\n\n", style="bold red")
        text.append(f"{self.error or 'the last save failed'}\n\n")
        text.append("r  retry saving (then quit)\nd  quit and lose them (exit code 1)\nEsc  back to annotating",
                    style="bold")
        return text

    def update(self, pending: int, error: str | None) -> None:
        self.pending, self.error = pending, error
        self.query_one("#confirm-message", Static).update(self._text())

    def action_answer(self, answer: str) -> None:
        if answer == "retry":
            session = self.app.session
            if not session.flush():
                self.update(session.pending, session.status.error)
                return
            answer = "saved"
        self.dismiss(answer)
