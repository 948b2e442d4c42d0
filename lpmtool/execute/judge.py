"""Judge a run against the simulator's ground truth, after the arm has finished (the arm never reads it).

Bodies are identified through the ground-truth matching of world-model objects (`Grounder`'s ``true_ids``:
the true object owning most of a candidate's pixels); poses are the bodies' axis-aligned boxes recorded at the
run's checkpoints (`Run.snapshots`). Checks, each with its reason:

- pick: after the lift, the referent's lowest point is at least `LIFTED` (10 cm) above the table, and no other
  object is;
- place: after the release and settling, ``near``: the referent's footprint is within `NEAR_MAX` (15 cm) of the
  landmark's and it is not on top of it; ``on``: its centre is over the landmark's footprint and its lowest point
  at least the landmark's top less 2 cm; ``in``: its centre is inside the landmark's rim (the inner half-width)
  and below the rim's top;
- collateral: no other object moved more than `MOVED_MAX` (3 cm) between the start and the end.

Each failed check names its kind for the benchmark: ``perception`` (a referent that matches no true object),
``grasp`` (pick), ``place``.
"""

from __future__ import annotations

import numpy as np

LIFTED = 0.10
NEAR_MAX = 0.15
MOVED_MAX = 0.03


def _centre(box) -> np.ndarray:
    return (np.asarray(box[0]) + np.asarray(box[1])) / 2


def _gap(a, b) -> float:
    """Horizontal distance between two boxes' footprints (0 when they overlap)."""
    d = np.maximum(0.0, np.maximum(np.asarray(a[0][:2]) - b[1][:2], np.asarray(b[0][:2]) - a[1][:2]))
    return float(np.linalg.norm(d))


def relation_holds(relation: str, ref, land) -> tuple[bool, str]:
    """Whether box `ref` is near / on / in box `land` (world axis-aligned boxes), and why."""
    rc, lc = _centre(ref), _centre(land)
    over = bool(np.all(rc[:2] >= np.asarray(land[0][:2]) - 0.01) and np.all(rc[:2] <= np.asarray(land[1][:2]) + 0.01))
    if relation == "near":
        gap = _gap(ref, land)
        on_top = over and ref[0][2] > land[1][2] - 0.02
        ok = gap <= NEAR_MAX and not on_top
        why = f"footprints {gap * 100:.1f} cm apart" + (", but on top of it" if on_top else "")
        return ok, why
    if relation == "on":
        ok = over and ref[0][2] >= land[1][2] - 0.02
        return ok, (f"centre {'over' if over else 'not over'} the landmark, bottom at {ref[0][2] * 100:.1f} cm, "
                    f"landmark top at {land[1][2] * 100:.1f} cm")
    if relation == "in":
        inner = 0.5 * float(min(np.asarray(land[1][:2]) - land[0][:2]))
        off = float(np.linalg.norm(rc[:2] - lc[:2]))
        ok = off <= inner and rc[2] < land[1][2]
        return ok, (f"centre {off * 100:.1f} cm from the rim's centre (inside within {inner * 100:.1f} cm), "
                    f"{'below' if rc[2] < land[1][2] else 'above'} the rim")
    return False, f"unknown relation {relation!r}"


def judge(steps, run, true_index: dict[str, int | None], names: list[str]) -> list[dict]:
    """The checks of a run. `true_index`: world-model id -> index of the matched true body (None: no match);
    `names`: the true objects' ids in body order (for the reasons)."""
    checks: list[dict] = []
    involved: set[int] = set()

    def body(obj_id: str, what: str) -> int | None:
        idx = true_index.get(obj_id)
        if idx is None:
            checks.append({"check": what, "ok": False, "kind": "perception",
                           "reason": f"{obj_id} matches no object of the scene"})
        return idx

    for i, step in enumerate(steps):
        if step.action == "place" and step.relation is None:
            continue  # putting a picked object back before the next pick: not a constraint
        outcome = run.outcomes[i] if i < len(run.outcomes) else None
        label = step.constraint or f"{step.action}({step.referent})"
        ref = body(step.referent, label)
        if ref is None:
            continue
        involved.add(ref)
        if outcome is None:
            checks.append({"check": label, "ok": False, "kind": step.action if step.action == "place" else "grasp",
                           "reason": "not attempted: an earlier step failed"})
            continue
        if not outcome["ok"]:
            checks.append({"check": label, "ok": False, "kind": "grasp" if step.action == "pick" else "place",
                           "reason": outcome["reason"]})
            continue
        snap = run.snapshots[f"after:{i}"]
        if step.action == "pick":
            bottom = float(snap[ref][0][2])
            others = [names[b] for b, box in enumerate(snap) if b != ref and box[0][2] >= LIFTED]
            ok = bottom >= LIFTED and not others
            why = f"{names[ref]} ({step.referent}) is {bottom * 100:.1f} cm above the table"
            if others:
                why += f"; also lifted: {', '.join(others)}"
            elif bottom < LIFTED:
                held = outcome.get("body_index")
                if held is not None and held != ref:
                    why += f"; the suction cup took {names[held]} instead"
            checks.append({"check": label, "ok": ok, "kind": "grasp", "reason": why})
        elif step.landmark is not None and step.landmark.startswith("region:"):
            from lpmtool.execute.plan import region_bounds

            region = step.landmark.split(":", 1)[1]
            lo, hi = region_bounds(region)
            y = float(_centre(snap[ref])[1])
            on_table = float(snap[ref][0][2]) < LIFTED
            ok = lo <= y <= hi and on_table
            checks.append({"check": label, "ok": ok, "kind": "place",
                           "reason": f"{names[ref]} at y {y * 100:+.1f} cm ({region}: {lo * 100:+.1f} to "
                                     f"{hi * 100:+.1f} cm){'' if on_table else ', not on the table'}"})
        else:
            land = body(step.landmark, label)
            if land is None:
                continue
            involved.add(land)
            ok, why = relation_holds(step.relation, snap[ref], snap[land])
            if not ok and step.notes:
                why += " (" + "; ".join(step.notes) + ")"
            checks.append({"check": label, "ok": ok, "kind": "place",
                           "reason": f"{names[ref]} {step.relation} {names[land]}: {why}"})
    start, end = run.snapshots["start"], run.snapshots["end"]
    moved = []
    for b, (s, e) in enumerate(zip(start, end, strict=True)):
        if b in involved and not any(st.action == "place" and true_index.get(st.landmark) == b for st in steps):
            continue  # the referents move by design; a landmark must stay
        d = float(np.linalg.norm(_centre(e) - _centre(s)))
        if d > MOVED_MAX:
            moved.append(f"{names[b]} {d * 100:.1f} cm")
    checks.append({"check": "others still", "ok": not moved, "kind": "place" if any(
        s.action == "place" for s in steps) else "grasp",
        "reason": "no other object moved more than 3 cm" if not moved else "moved: " + ", ".join(moved)})
    return checks
