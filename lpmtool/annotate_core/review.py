"""Reviewing a suggestion symbol by symbol: its difference from a node, and accepting or rejecting each part alone.

A suggestion (the rule-based pre-annotation, or the trained LPM) for a node differs from what the node holds in
symbols to add (suggested, not on the node) and symbols to remove (on the node, not suggested). Accepting one
difference applies only it, as one saved edit (undo brings it back); rejecting one keeps the node as it is and
hides that difference for the rest of the session (a rejection changes no annotation, so nothing is written).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from lpmtool.errors import BadInput


@dataclass(frozen=True)
class Difference:
    """One symbol on which the suggestion and the node differ: ``add`` when the suggestion has it and the node does
    not, otherwise the node has it and the suggestion does not."""

    symbol: str
    add: bool

    def __str__(self) -> str:
        return f"{'+' if self.add else '−'} {self.symbol}"


class SuggestionReview:
    """The differences between a session's nodes and a suggester's, and per-difference accept and reject.

    Parameters
    ----------
    session
        The `lpmtool.annotate_core.session.AnnotationSession` whose nodes are edited (through `set_node`, so every
        accepted difference is validated and saved like any edit).
    """

    def __init__(self, session: Any) -> None:
        self.session = session
        self._rejected: set[tuple[str, str, str, str, str, bool]] = set()

    def _key(self, iid: str, space: str, address: str, source: int, difference: Difference) -> tuple:
        return (iid, space, address, self.session.suggesters[source].name, difference.symbol, difference.add)

    def differences(self, iid: str, space: str, address: str, source: int = 0) -> list[Difference] | None:
        """The node's differences from the suggestion not rejected yet: additions in the suggestion's order, then
        removals in the node's order; None when the suggester has nothing for this space."""
        suggestion = self.session.suggestion(iid, space, source)
        if suggestion is None:
            return None
        suggested = suggestion.get(address, ())
        current = self.session.symbols(iid, space, address)
        out = [Difference(s, True) for s in suggested if s not in current]
        out += [Difference(s, False) for s in current if s not in suggested]
        return [d for d in out if self._key(iid, space, address, source, d) not in self._rejected]

    def rejected(self, iid: str, space: str, address: str, source: int = 0) -> int:
        """How many differences of this node were rejected (and are therefore not listed)."""
        name = self.session.suggesters[source].name
        return sum(1 for k in self._rejected if k[:4] == (iid, space, address, name))

    def accept(self, iid: str, space: str, address: str, difference: Difference, source: int = 0) -> Any:
        """Apply this one difference to the node (one saved edit); `BadInput` when it is not a difference now."""
        self._check(iid, space, address, difference, source)
        symbols = list(self.session.symbols(iid, space, address))
        name = self.session.suggesters[source].name
        if difference.add:
            symbols.append(difference.symbol)
            what = f"added {difference.symbol} to {address}"
        else:
            symbols.remove(difference.symbol)
            what = f"removed {difference.symbol} from {address}"
        return self.session.set_node(iid, space, address, symbols, f"{what} (accepted from the {name} suggestion)")

    def reject(self, iid: str, space: str, address: str, difference: Difference, source: int = 0) -> str:
        """Keep the node as it is for this difference and stop listing it; returns what was done, for the status."""
        self._check(iid, space, address, difference, source)
        self._rejected.add(self._key(iid, space, address, source, difference))
        kept = "left out" if difference.add else "kept"
        return f"rejected {difference} on {address}: {difference.symbol} {kept}"

    def _check(self, iid: str, space: str, address: str, difference: Difference, source: int) -> None:
        if difference not in (self.differences(iid, space, address, source) or ()):
            raise BadInput(f"{difference} is not a difference between {address} and the suggestion any more")
