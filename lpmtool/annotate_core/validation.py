"""Checks of one symbol on one node while annotating, and of node maps read back from an annotator's file.

The TUI offers symbols from the spaces themselves, so an edit can only go wrong through a stale or hand-edited
file, or through a scene whose object ids changed; these checks catch both, with the same one-line messages the
symbol parsers give (``conditional pair 'gd:sphere|rd:left' is outside the five families (...)``).
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping, Sequence

from lpmtool.errors import BadInput


def check_symbol(space: str, symbol: str, object_ids: Collection[str] | None = None) -> None:
    """Raise `BadInput` if `symbol` is not in `space` (``perceptual``: Γ^P's 124 symbols; ``task``: Γ^S, with
    every referenced object in `object_ids` when those are known)."""
    if space == "perceptual":
        from lpmtool.symbols import parse_symbol

        parse_symbol(symbol)
    elif space == "task":
        from lpmtool.symbols import parse_task_symbol

        parse_task_symbol(symbol, object_ids)
    else:
        raise BadInput(f"unknown space {space!r} (use 'perceptual' or 'task')")


def record_problems(space: str, nodes: Mapping[str, Sequence[str]], addresses: Iterable[str],
                    object_ids: Collection[str] | None = None) -> list[str]:
    """Every problem of a node map against its instruction's phrase addresses and scene, as short messages
    ``nodes['/0']: unknown perceptual symbol 'cd:purple'``; empty when the map is valid."""
    known = list(addresses)
    problems = []
    for addr, syms in nodes.items():
        if addr not in known:
            problems.append(f"nodes[{addr!r}]: no phrase at this address (the tree has {', '.join(known)})")
            continue
        for sym in syms:
            try:
                check_symbol(space, sym, object_ids)
            except BadInput as exc:
                problems.append(f"nodes[{addr!r}]: {exc}")
    missing = [a for a in known if a not in nodes]
    if missing:
        problems.append(f"nodes: missing phrase address(es) {', '.join(missing)}")
    return problems
