"""Pane 2, the parse tree: the instruction, one node per phrase with how many Γ^P / Γ^S symbols it holds, and the
problems found in the annotator's saved file."""

from __future__ import annotations

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.message import Message
from textual.widgets import Static, Tree

from lpmtool.annotate.panes.base import Pane, put
from lpmtool.annotate.widgets import PhraseTree

#: the tree pane's bottom line: what the counts on every node mean (they were explained only in docs/ANNOTATE.md)
LEGEND = " P3 S2 = 3 Γ^P + 2 Γ^S symbols on the node "


class TreePane(Pane):
    """The parse tree of the instruction shown; moving its cursor (↑/↓, j/k anywhere) chooses the node that the
    suggestion, the symbol lists and the object table work on (`NodeChosen`). Enter goes on to the symbols."""

    NUMBER, NAME = 2, "Tree"
    BINDINGS = [Binding("enter", "to_symbols", "Edit symbols", id="tree-enter",
                        tooltip="Go to the symbol list of the node", priority=True)]

    class NodeChosen(Message):
        def __init__(self, address: str) -> None:
            super().__init__()
            self.address = address

    class ToSymbols(Message):
        pass

    def compose(self) -> ComposeResult:
        yield Static("", id="text")
        yield PhraseTree("", id="tree")
        with VerticalScroll(id="problems-box"):
            yield Static("", id="problems")

    def on_mount(self) -> None:
        self.border_subtitle = LEGEND
        self.tree.show_root = True

    @property
    def tree(self) -> PhraseTree:
        return self.query_one("#tree", PhraseTree)

    def show(self, inst, reviewed: bool) -> None:
        """Put the instruction's text in the title and above, and rebuild the tree (the cursor goes to ``/``)."""
        self.show_state(inst, reviewed)
        tree = self.tree
        tree.reset(self.node_label(inst.id, inst.phrases), data=inst.phrases.address)

        def add(node, phrase) -> None:
            for child in phrase.children:
                add(node.add(self.node_label(inst.id, child), data=child.address, expand=True), child)

        add(tree.root, inst.phrases)
        tree.root.expand_all()

    def show_state(self, inst, reviewed: bool) -> None:
        self.set_title(f"{inst.id} · {'reviewed' if reviewed else 'not reviewed'}")
        put(self.query_one("#text", Static), Text(f"“{inst.text}”", style="bold cyan"))

    def node_label(self, iid: str, phrase) -> Text:
        s = self.app.session
        gp = len(s.symbols(iid, "perceptual", phrase.address))
        gs = len(s.symbols(iid, "task", phrase.address))
        # address and counts first: long phrases are cut at the column's edge
        return Text.assemble((phrase.type, "bold magenta"), " ", (phrase.address, "dim"), " ",
                             (f"P{gp}", "green" if gp else "dim"), " ", (f"S{gs}", "green" if gs else "dim"),
                             f" “{phrase.text}”")

    def relabel(self, inst) -> None:
        """New counts on the nodes whose counts changed (only those lines repaint)."""

        def walk(node) -> None:
            label = self.node_label(inst.id, inst.phrases.find(node.data))
            if label.plain != node.label.plain:
                node.set_label(label)
            for child in node.children:
                walk(child)

        walk(self.tree.root)

    def move_cursor(self, address: str) -> None:
        tree = self.tree
        for line in range(tree.last_line + 1):
            node = tree.get_node_at_line(line)
            if node is not None and node.data == address:
                tree.move_cursor(node)
                return

    def show_problems(self, problems: list[str]) -> None:
        content = Text("⚠ " + "\n⚠ ".join(problems), style="bold red") if problems else Text("")
        box = self.query_one("#problems", Static)
        if getattr(box, "_put_key", None) != content.markup:  # a scrolled box: its height follows the text
            box._put_key = content.markup
            box.update(content)

    def on_tree_node_highlighted(self, event: Tree.NodeHighlighted) -> None:
        event.stop()
        if event.node.data is not None:
            self.post_message(self.NodeChosen(event.node.data))

    def action_to_symbols(self) -> None:
        self.post_message(self.ToSymbols())
