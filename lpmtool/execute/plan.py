"""Plan the arm's motions from the planning constraints and the world model only (never the ground truth).

A constraint ``constraint:pick(c3)`` becomes: approach above the object, descend onto its top, grasp, lift
`LIFT` (15 cm). ``constraint:place(c3,near|on|in,c5)`` becomes the pick of ``c3`` (unless it is already held)
followed by carrying it to the landmark and releasing it (an object still held from an earlier pick is first
put back where it was taken: the cup holds one object at a time):

- ``near``: beside the landmark, `NEAR_GAP` from its footprint, on the side facing where the referent came from
  (turned in 45° steps away from any other perceived object's footprint), lowered to just above the table; the
  other 45° directions are kept as alternatives: if the held object touches something on the way down (an
  object the world model does not hold, as in an adaptive Υ*), the arm lifts it and tries the next one;
- ``on``: above the landmark's centre, released just above its top;
- ``in``: above the landmark's centre (a cup); an object narrower than the cup's opening is lowered into it and
  released halfway down, a wider one just above the rim (it will not go in: the judge says so).

Everything comes from the perceived properties: ``position`` (``pd:6dof``/``pd:3dof``), else the centre of
``obb`` or ``aabb``; the top from the box (or the position plus the registered model's half height); footprints
from the boxes. The grasp point is the top of the object above its centre; for an open cup (``pose_model`` or
label ``cup``) a point on the rim, since the centre is over the opening. A referent wider than
`MAX_GRASP_WIDTH` or taller than the arm can lift over the table is refused with the reason.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

LIFT = 0.15  # m the object is lifted by a pick
APPROACH = 0.08  # m above the grasp point where the descent starts
NEAR_GAP = 0.04  # m between the landmark's and the placed object's footprints for "near"
RELEASE_CLEARANCE = 0.008  # m above the support surface where the object is released
CARRY_CLEARANCE = 0.03  # m between a carried object's bottom and the tallest thing it passes over
TALLEST = 0.25  # m: the tallest catalogue object (objects the world model leaves out are passed over too)
CUP_WALLS = 0.014  # m: both walls of a cup plus play
IN_DEPTH = 0.5  # "in": the object's bottom is released at this fraction of the cup's height
MAX_GRASP_WIDTH = 0.30  # m: wider referents do not fit the suction cup's workspace (refused)
MAX_HEIGHT = 0.40  # m: taller referents cannot be lifted 15 cm inside the arm's reach
_PICK = re.compile(r"^constraint:pick\(([^,()]+)\)$")
_PLACE = re.compile(r"^constraint:place\(([^,()]+),(near|in|on),([^,()]+)\)$")


class PlanError(Exception):
    """The constraints cannot be planned from the world model (the message says why)."""


@dataclass(frozen=True)
class Footprint:
    """What the planner knows of one perceived object."""

    id: str
    centre: np.ndarray  # (3,) table frame
    top: float  # m above the table
    half_size: np.ndarray  # (2,) half extents of the footprint along x, y (axis-aligned)
    radius: float  # m: bounding radius of the footprint
    is_cup: bool
    yaw: float = 0.0  # rad: direction of the footprint's long side
    half_long: float = 0.0  # m: half extents along and across the long side
    half_short: float = 0.0


@dataclass
class Step:
    """One action of the plan: a ``pick`` (approach, grasp, lift) or a ``place`` (carry, release)."""

    action: str  # pick | place
    referent: str
    grasp: np.ndarray | None = None  # pick: the point on the object's top the suction cup goes to
    target: np.ndarray | None = None  # place: where the grasp point goes before release (x, y, release z)
    relation: str | None = None
    landmark: str | None = None
    carry_height: float | None = None  # place: the tool's travel height, the held object clear of everything
    tool_yaw: float = 0.0  # rad about z of the tool; the Panda hand is 21 cm wide along yaw + 90°
    alternatives: list[tuple[np.ndarray, float]] = field(default_factory=list)  # near: (point, tool yaw), in order
    constraint: str = ""
    notes: list[str] = field(default_factory=list)


def parse_constraint(text: str) -> tuple[str, str, str | None, str | None]:
    """(action, referent, relation, landmark) of a constraint string."""
    m = _PICK.match(text.strip())
    if m:
        return "pick", m.group(1), None, None
    m = _PLACE.match(text.strip())
    if m:
        return "place", m.group(1), m.group(2), m.group(3)
    raise PlanError(f"not a planning constraint: {text!r}")


def footprint(world_model, object_id: str) -> Footprint:
    """The planner's view of a perceived object (PlanError when the world model lacks what it needs)."""
    try:
        obj = world_model.object(object_id)
    except KeyError:
        raise PlanError(f"{object_id} is not in the world model") from None
    centre = top = half = None
    yaw, own = 0.0, None
    if obj.has("obb"):
        c, ext, rot = (np.asarray(v, float) for v in obj.get("obb"))
        corners = np.abs(rot[:2, :2]) @ (ext[:2] / 2)
        centre, top, half = c, float(c[2] + ext[2] / 2), corners
        yaw = math.atan2(rot[1, 0], rot[0, 0]) if ext[0] >= ext[1] else math.atan2(rot[1, 1], rot[0, 1])
        own = (float(max(ext[:2])) / 2, float(min(ext[:2])) / 2)
    elif obj.has("aabb"):
        lo, hi = (np.asarray(v, float) for v in obj.get("aabb"))
        centre, top, half = (lo + hi) / 2, float(hi[2]), (hi[:2] - lo[:2]) / 2
    if obj.has("position"):
        pos = np.asarray(obj.get("position"), float)
        if top is None:  # a position only (pd:3dof rests the centre at half the height): the top is twice it
            top, half = float(2 * pos[2]), np.array([0.03, 0.03])
        centre = pos
    if centre is None:
        raise PlanError(f"the world model has no position or box for {object_id}: nothing to plan with")
    is_cup = obj.get("pose_model") == "cup" or obj.get("label") == "cup"
    own = own or (float(max(half)), float(min(half)))
    return Footprint(id=object_id, centre=centre, top=top, half_size=half, radius=float(np.linalg.norm(half)),
                     is_cup=is_cup, yaw=yaw, half_long=own[0], half_short=own[1])


def grasp_point(fp: Footprint) -> np.ndarray:
    """Top of the object over its centre; on the rim, on the robot's side, for an open cup."""
    point = np.array([fp.centre[0], fp.centre[1], fp.top])
    if fp.is_cup:
        point[0] -= max(0.0, float(min(fp.half_size)) - 0.004)
    return point


def _near_targets(ref: Footprint, land: Footprint, others: list[Footprint], grasp_offset: float,
                  ) -> list[tuple[np.ndarray, float]]:
    """Release points beside the landmark with their tool yaws, best first: the referent's own side first, then
    turning away from it in 45° steps; points clear of every other perceived footprint (and on the table)
    before the others. The tool turns the held object's long side across the line to the landmark (it was
    grasped with the tool at yaw 0), so only its short half-width needs room."""
    away = ref.centre[:2] - land.centre[:2]
    base = math.atan2(away[1], away[0]) if np.linalg.norm(away) > 1e-6 else math.pi
    elongated = ref.half_long > 1.25 * ref.half_short
    reach = ref.half_short if elongated else ref.radius * 0.8
    dist = land.radius * 0.8 + reach + NEAR_GAP
    scored = []
    for rank, k in enumerate((0, 1, -1, 2, -2, 3, -3, 4)):
        a = base + k * math.pi / 4
        xy = land.centre[:2] + dist * np.array([math.cos(a), math.sin(a)])
        clear = min((float(np.linalg.norm(xy - o.centre[:2])) - o.radius - reach for o in others),
                    default=np.inf)
        clear = min(clear, 0.34 - abs(xy[0]) - reach, 0.49 - abs(xy[1]) - reach)  # on the 0.7 x 1.0 m table
        yaw = _wrap(a + math.pi / 2 - ref.yaw) if elongated else _wrap(a)
        scored.append((clear <= 0.01, rank if clear > 0.01 else -clear, xy, yaw))
    scored.sort(key=lambda t: (t[0], t[1]))
    return [(np.array([xy[0], xy[1], grasp_offset + RELEASE_CLEARANCE]), yaw) for _, _, xy, yaw in scored]


def _wrap(angle: float) -> float:
    """An angle modulo pi in [-pi/2, pi/2) (the tool and the objects are symmetric under a half-turn)."""
    return (angle + math.pi / 2) % math.pi - math.pi / 2


def plan(world_model, constraints: list[str]) -> list[Step]:
    """The steps that carry out `constraints` in `world_model` (PlanError with the reason when impossible)."""
    steps: list[Step] = []
    held: str | None = None
    for text in constraints:
        action, ref_id, relation, land_id = parse_constraint(text)
        ref = footprint(world_model, ref_id)
        if held is not None and held != ref_id:  # the suction cup holds one object: put the last one back
            back = next(s.grasp for s in reversed(steps) if s.action == "pick" and s.referent == held)
            steps.append(Step("place", held, target=back + [0.0, 0.0, RELEASE_CLEARANCE],
                              carry_height=float(back[2]) + CARRY_CLEARANCE))
            held = None
        if held != ref_id:
            if 2 * ref.radius / math.sqrt(2) > MAX_GRASP_WIDTH:
                raise PlanError(f"{ref_id} is too big to grasp ({2 * float(max(ref.half_size)):.2f} m wide; the "
                                f"suction cup handles up to {MAX_GRASP_WIDTH:.2f} m)")
            if ref.top > MAX_HEIGHT:
                raise PlanError(f"{ref_id} is too tall to lift ({ref.top:.2f} m)")
            steps.append(Step("pick", ref_id, grasp=grasp_point(ref), constraint=text if action == "pick" else ""))
            held = ref_id
        if action == "pick":
            continue
        land = footprint(world_model, land_id)
        grasp = next(s.grasp for s in reversed(steps) if s.action == "pick" and s.referent == ref_id)
        offset = float(grasp[2]) - max(0.0, float(ref.centre[2]) - (ref.top - float(ref.centre[2])))
        others = [footprint(world_model, o.id) for o in world_model.objects if o.id not in (ref_id, land_id)
                  and (o.has("position") or o.has("obb") or o.has("aabb"))]
        yaw = 0.0
        if relation == "near":
            alternatives = _near_targets(ref, land, others, offset)
            target, yaw = alternatives[0]
        else:
            alternatives = []
            target = np.array([land.centre[0], land.centre[1], land.top + offset + RELEASE_CLEARANCE])
            if relation == "in" and 2 * float(max(ref.half_size)) < 2 * float(min(land.half_size)) - CUP_WALLS:
                # it fits through the rim: lowered into the cup, released halfway down
                target[2] = IN_DEPTH * land.top + offset
        carry = CARRY_CLEARANCE + offset + max([TALLEST] + [o.top for o in others] + [land.top])
        steps.append(Step("place", ref_id, target=target, relation=relation, landmark=land_id, constraint=text,
                          carry_height=carry, alternatives=alternatives[1:], tool_yaw=yaw))
        held = None
    return steps
