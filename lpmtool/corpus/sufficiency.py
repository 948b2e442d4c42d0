"""Is a perception configuration sufficient (and each of its symbols necessary) for an instruction in a scene?

This simulates, on the ground truth, what docs/CONTRACTS.md "perception" says a configuration computes, with
perfect detectors: segmentation finds every object; an independent symbol ``A`` runs on every object; ``A|B``
runs B on every object and A on B's positives; ``cd/gd/ld/rd:v`` are positive where the property equals v,
``bd/pd`` on every object they ran on, ``A|B`` where both are. Υ* is the objects positive for at least one
selecting symbol (`lpmtool.symbols.selecting`: ``bd`` and ``rd`` select only when nothing else does), each
with only the properties computed for it (`View`s). The configuration is *sufficient* when the
command resolves on Υ* to the same constraints as on the full ground truth, every picked object has a 6-DOF
pose and every landmark a position. The gold annotator's root symbols are checked this way in the tests and by
the generator; the check is a test of the guide, perception itself never runs it.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import replace

from lpmtool.corpus.meaning import Action, Pick, Place
from lpmtool.corpus.resolve import Unresolved, View, constraints, referents
from lpmtool.symbols import parse_symbol, selecting

_PROPERTY = {"cd": "color", "gd": "geometry", "ld": "label", "rd": "region"}


def _positive(family: str, value: str, truth: View) -> bool:
    if family in _PROPERTY:
        return getattr(truth, _PROPERTY[family]) == value
    return True  # bd, pd: positive on every object they ran on


def _run(family: str, value: str, truth: View, known: dict[str, object]) -> None:
    if family in _PROPERTY:
        known[_PROPERTY[family]] = getattr(truth, _PROPERTY[family])
    elif family == "bd":
        known["volume"], known["aabb"] = truth.volume, truth.aabb
    elif family == "pd":
        known["position"] = truth.position
        known["pose6"] = bool(known.get("pose6")) or value == "6dof"


def perceive(truth: Sequence[View], symbols: Iterable[str]) -> list[View]:
    """Υ*: the views a configuration yields on the ground truth (objects in the truth's order)."""
    known: dict[str, dict[str, object]] = {v.id: {} for v in truth}
    positive: set[str] = set()
    parsed = [parse_symbol(name) for name in symbols]
    members = set(selecting(parsed))
    for sym in parsed:
        el, cond = sym.element, sym.condition
        for v in truth:
            if cond is None:
                _run(el.family, el.value, v, known[v.id])
                if sym in members and _positive(el.family, el.value, v):
                    positive.add(v.id)
                continue
            _run(cond.family, cond.value, v, known[v.id])
            if _positive(cond.family, cond.value, v):
                _run(el.family, el.value, v, known[v.id])
                if sym in members and _positive(el.family, el.value, v):
                    positive.add(v.id)
    return [replace(View(id=v.id), **known[v.id]) for v in truth if v.id in positive]  # type: ignore[arg-type]


def sufficient(actions: Sequence[Action], truth: Sequence[View], symbols: Iterable[str]) -> tuple[bool, str]:
    """(ok, why not): does the configuration let the command resolve to its true constraints?"""
    want = constraints(actions, truth)
    seen = perceive(truth, symbols)
    try:
        got = constraints(actions, seen)
    except Unresolved as exc:
        return False, str(exc)
    if got != want:
        return False, f"resolves to {got} instead of {want}"
    by_id = {v.id: v for v in seen}
    for a in actions:
        for v in referents(a.target, seen):
            if not by_id[v.id].pose6:
                return False, f"{v.id} ({a.target.text!r}) is moved without a 6-DOF pose"
        if isinstance(a, Place):
            for v in referents(a.landmark, seen):
                if by_id[v.id].position is None:
                    return False, f"landmark {v.id} ({a.landmark.text!r}) has no position"
        assert isinstance(a, Pick | Place)
    return True, ""


def _disjuncts(actions: Sequence[Action]) -> set[str]:
    """``ld:v`` for every label of a disjunctive noun said ("box": a crackers box or a pudding box)."""
    from lpmtool.corpus.meaning import descriptions

    return {f"ld:{v}" for d in descriptions(list(actions)) if d.cls[0] == "labels"
            for v in d.cls[1]}  # type: ignore[union-attr]


def redundant(actions: Sequence[Action], truth: Sequence[View], symbols: Sequence[str]) -> list[str]:
    """The symbols of a sufficient configuration that could be dropped and leave it sufficient (should be []).

    A symbol serving one disjunct of a disjunctive noun ("the box": ``pd:6dof|ld:pudding_box`` beside
    ``pd:6dof|ld:crackers_box``) is necessary in the scenes that hold that disjunct; Γ^P depends on the words
    only, so it is never counted redundant here."""
    keep = _disjuncts(actions)
    out = []
    for i, s in enumerate(symbols):
        if any(part in keep for part in s.split("|")):
            continue
        ok, _ = sufficient(actions, truth, [*symbols[:i], *symbols[i + 1:]])
        if ok:
            out.append(s)
    return out
