"""The annotation app's keys, as data: one row per action, shown in the Footer and in the help screen.

Each action has a mnemonic letter (shown in the Footer; an ordinary binding, so letters still type into the
symbol filter) and an alias that is a priority binding (function keys, page keys, ctrl+...): the aliases keep
working while the filter box has focus, which is where shortcuts stop working in most annotation tools.
"""

from __future__ import annotations

from dataclasses import dataclass

from textual.binding import Binding


@dataclass(frozen=True)
class Key:
    id: str
    key: str  # mnemonic, shown in the Footer
    alias: str  # priority binding, works everywhere (also in the filter box)
    action: str
    description: str
    tooltip: str


KEYS: tuple[Key, ...] = (
    Key("next-instruction", "n", "pagedown", "next_instruction", "Next", "Next instruction in the filtered list"),
    Key("prev-instruction", "p", "pageup", "prev_instruction", "Prev", "Previous instruction in the filtered list"),
    Key("next-node", "j", "ctrl+down", "next_node", "Node↓", "Next phrase node of the parse tree"),
    Key("prev-node", "k", "ctrl+up", "prev_node", "Node↑", "Previous phrase node of the parse tree"),
    Key("toggle-symbol", "space", "ctrl+t", "toggle_symbol", "Toggle",
        "Toggle the highlighted symbol on the node (Enter in the filter box does the same)"),
    Key("accept-node", "a", "f2", "accept_node", "Accept node",
        "Replace the node's symbols in this tab by the suggestion (rule-based annotator, or model)"),
    Key("accept-instruction", "A", "f3", "accept_instruction", "Accept all",
        "Replace every node of both spaces by the suggestion"),
    Key("accept-difference", "plus", "ctrl+g", "accept_difference", "Accept diff",
        "Accept the highlighted difference from the suggestion (pane 3): add or remove that one symbol"),
    Key("reject-difference", "minus", "ctrl+r", "reject_difference", "Reject diff",
        "Reject the highlighted difference: the node stays as it is for that symbol, and it is no longer listed"),
    Key("clear-node", "x", "f4", "clear_node", "Clear", "Remove every symbol of the node in this tab"),
    Key("clear-instruction", "X", "ctrl+x", "clear_instruction", "Clear all",
        "Remove every symbol of every node of the instruction, in both spaces (one undo brings them back)"),
    Key("carry-up", "c", "ctrl+b", "carry_up", "Copy up",
        "Set the node's symbols in this tab to those of its child phrases together (build a tree bottom-up)"),
    Key("pick-objects", "o", "ctrl+o", "pick_objects", "Objects",
        "Choose the node's objects in the object table: ↑/↓, Space/Enter toggles object:<id>, Esc back"),
    Key("mark-reviewed", "r", "f5", "mark_reviewed", "Reviewed", "Mark the instruction reviewed (again: unmark)"),
    Key("next-unreviewed", "u", "f6", "next_unreviewed", "Unreviewed", "Jump to the next instruction not reviewed"),
    Key("undo", "z", "ctrl+z", "undo", "Undo", "Undo the last edit (it is saved, like every edit)"),
    Key("redo", "y", "ctrl+y", "redo", "Redo", "Redo the last undone edit"),
    Key("focus-filter", "slash", "ctrl+f", "focus_filter", "Filter symbols",
        "Type to filter the symbol list; Escape goes back to the list"),
    Key("switch-tab", "t", "f7", "switch_tab", "Γ^P/Γ^S", "Switch between the Γ^P and Γ^S tabs"),
    Key("cycle-filter", "f", "f8", "cycle_filter", "List filter",
        "Cycle the instruction filter: all, not reviewed, changed, disagreements, low confidence"),
    Key("cycle-order", "O", "f10", "cycle_order", "Order",
        "Switch the instruction order: corpus order, least model confidence first (active learning)"),
    Key("suggestion-source", "s", "f9", "cycle_source", "Source", "Switch the suggestion source (rules / model)"),
    Key("help", "question_mark", "f1", "help", "Help", "Show every key"),
    Key("quit", "q", "ctrl+q", "quit", "Quit",
        "Quit (everything is already saved; if a save failed, asks first); Ctrl+C too"),
)

#: the Footer shows these (in this order: help and quit first, so that they are visible from 100 columns); the
#: others are in the help screen and work all the same
FOOTER = ("help", "quit", "next-instruction", "prev-instruction", "next-node", "prev-node", "accept-node",
          "accept-difference", "reject-difference", "clear-node", "clear-instruction", "carry-up", "pick-objects", "mark-reviewed", "undo", "focus-filter",
          "switch-tab", "suggestion-source")


#: mnemonics that never occur in a symbol name, so they can be priority bindings too: typed quickly after each
#: other, the keys that follow "/" then already reach the filter box (a bubbling binding acts too late)
NEVER_TYPED = ("slash", "question_mark")


def bindings() -> list[Binding]:
    """The app's `Binding`s: the mnemonic (shown) and the priority alias (hidden from the Footer) per action."""
    out = []
    by_id = {k.id: k for k in KEYS}
    for k in [by_id[i] for i in FOOTER] + [k for k in KEYS if k.id not in FOOTER]:
        out.append(Binding(k.key, k.action, k.description, id=k.id, tooltip=k.tooltip, show=k.id in FOOTER,
                           priority=k.key in NEVER_TYPED))
        out.append(Binding(k.alias, k.action, k.description, show=False, priority=True, id=f"{k.id}-alias",
                           tooltip=k.tooltip))
    # Tab / Shift+Tab go from pane to pane (the footer says where Tab goes); priority, so the filter box too
    out.append(Binding("tab", "focus_pane(1)", "Next pane", show=False, priority=True, id="next-pane",
                       tooltip="The focus to the next pane: 1 Instructions, 2 Tree, 3 Suggestion, 4 Symbols, "
                               "5 Scene"))
    out.append(Binding("shift+tab", "focus_pane(-1)", "Previous pane", show=False, priority=True, id="prev-pane",
                       tooltip="The focus to the previous pane"))
    # Ctrl+C quits like q (Textual's default only says how to quit), asking first when edits are unsaved
    out.append(Binding("ctrl+c", "quit", "Quit", show=False, priority=True, id="quit-ctrl-c", tooltip="Quit"))
    return out


def key_label(key: str) -> str:
    named = {"question_mark": "?", "slash": "/", "plus": "+", "minus": "-", "pagedown": "PgDn", "pageup": "PgUp", "space": "Space"}
    if key in named:
        return named[key]
    if len(key) > 1 and key[0] == "f" and key[1:].isdigit():
        return key.upper()
    return key.replace("ctrl+", "Ctrl+").replace("down", "↓").replace("up", "↑")
