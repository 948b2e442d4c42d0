"""Plan the arm's motions from the planning constraints and the world model only (never the ground truth).

A constraint ``constraint:pick(c3)`` becomes: approach above the object, descend onto its top, grasp, lift
`LIFT` (15 cm). ``constraint:place(c3,near|on|in,c5)`` becomes the pick of ``c3`` (unless it is already held)
followed by carrying it to the landmark and releasing it (an object still held from an earlier pick is first
put back where it was taken: the cup holds one object at a time):

- ``near``: beside the landmark, 3 cm from its outline (6 or 9 cm when that ring is crowded), in one of 16
  directions starting from the side facing where the referent came from, the held object's long side across
  the line to the landmark; release points whose outline keeps `CLEAR` from every other perceived outline come
  first, the rest are alternatives: if the held object touches something on the way down (an object the world
  model does not hold, as in an adaptive Υ*), the arm lifts it and tries the next one clear of what it touched;
- ``on``: above the landmark's centre, released just above its top;
- ``in``: above the landmark's centre (a cup); an object narrower than the cup's opening is lowered into it and
  released halfway down, a wider one just above the rim (it will not go in: the judge says so);
- ``in|on`` a region (``constraint:place(c3,in,region:center)``): on the table, in that third of it (+y is the
  robot's left; the table is `TABLE_HALF`), at the free spot nearest the third's centre whose outline keeps
  `CLEAR` from every perceived outline and the third's borders `REGION_MARGIN`; the next free spots are the
  alternatives.

Everything comes from the perceived properties: ``position`` (``pd:6dof``/``pd:3dof``), else the centre of
``obb`` or ``aabb``; the top and the outline from the box, else from the object's model (the registered
``pose_model`` turned by the perceived ``orientation``, or the catalogue kind of its ``label``: perception's
shape library), else a guess (a 6 cm disc, the top at twice the centre's height). The grasp point is the top of
the object above its centre; for an open cup (``pose_model`` or label ``cup``, standing upright by its
registered orientation: a cup lying in a pile is taken on its side) a point on the rim, since the centre is
over the opening. A referent wider than `MAX_GRASP_WIDTH` or taller than the arm can lift over the
table is refused with the reason; one that cannot go into a cup is released over the rim, with a note saying
why.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

LIFT = 0.15  # m the object is lifted by a pick
APPROACH = 0.08  # m above the grasp point where the descent starts
NEAR_GAPS = (0.03, 0.06, 0.09)  # m between the landmark's and the placed object's outlines for "near" (the
# judge allows 15 cm): the nearest ring first, further ones when it is crowded
CLEAR = 0.015  # m a release point's outline keeps from every other perceived outline
TABLE_HALF = (0.35, 0.50)  # m: half the table's size (0.7 x 1.0 m)
GUESS = 0.03  # m: radius of an object known by its position only
ROD_LENGTH = 0.14  # m: the suction rod, from between the Panda's fingertips to the cup
HAND_HALF = (0.105, 0.03)  # m: half the hand's footprint, wide along the tool's yaw + 90°
HAND_MARGIN = 0.01  # m the hand keeps from perceived objects that reach its height
ENOUGH_SPOTS = 12  # clear release points after which further (farther) rings are not searched
RELEASE_CLEARANCE = 0.008  # m above the support surface where the object is released
CARRY_CLEARANCE = 0.03  # m between a carried object's bottom and the tallest thing it passes over
TALLEST = 0.25  # m: the tallest catalogue object (objects the world model leaves out are passed over too)
CUP_WALLS = 0.014  # m: both walls of a cup plus play
IN_DEPTH = 0.5  # "in": the object's bottom is released at this fraction of the cup's height
MAX_GRASP_WIDTH = 0.30  # m: wider referents do not fit the suction cup's workspace (refused)
MAX_HEIGHT = 0.40  # m: taller referents cannot be lifted 15 cm inside the arm's reach
REGION_MARGIN = 0.04  # m a spot in a region keeps its outline inside the region's third
REGION_GRID = 0.02  # m between the spots tried in a region
_PICK = re.compile(r"^constraint:pick\(([^,()]+)\)$")
_PLACE = re.compile(r"^constraint:place\(([^,()]+),(near|in|on),([^,()]+)\)$")


class PlanError(Exception):
    """The constraints cannot be planned from the world model (the message says why)."""


@dataclass(frozen=True)
class Footprint:
    """What the planner knows of one perceived object: where it is, how tall, and its outline on the table (an
    oriented rectangle, or a circle for a round object or one whose yaw is unknown)."""

    id: str
    centre: np.ndarray  # (3,) table frame
    top: float  # m above the table
    half_size: np.ndarray  # (2,) half extents of the footprint along x, y (axis-aligned)
    radius: float  # m: bounding radius of the footprint
    is_cup: bool
    yaw: float = 0.0  # rad: direction of the footprint's long side
    half_long: float = 0.0  # m: half extents along and across the long side
    half_short: float = 0.0
    round: bool = False  # the outline is a circle of radius `half_long`
    source: str = "box"  # where the outline comes from: box | model | guess

    def outline(self, xy: np.ndarray | None = None, yaw: float | None = None) -> Outline:
        """The outline, here or moved to `xy` and turned to `yaw`."""
        c = self.centre[:2] if xy is None else np.asarray(xy, float)[:2]
        return Outline(c, self.yaw if yaw is None else yaw, self.half_long, self.half_short, self.round)


_ANGLES = np.linspace(0.0, 2 * math.pi, 32, endpoint=False)
_CIRCLE = np.stack([np.cos(_ANGLES), np.sin(_ANGLES)], axis=1)
_SQUARE = _CIRCLE / np.abs(_CIRCLE).max(axis=1, keepdims=True)  # the unit square's perimeter, corners included


@dataclass(frozen=True)
class Outline:
    """A footprint on the table: an oriented rectangle (centre, yaw, half extents), or a circle."""

    centre: np.ndarray
    yaw: float
    half_long: float
    half_short: float
    round: bool

    def sdf(self, points: np.ndarray) -> np.ndarray:
        """Signed distance of (N, 2) points to the outline (negative inside)."""
        d = points - self.centre
        if self.round:
            return np.sqrt((d * d).sum(axis=1)) - self.half_long
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        qx = np.abs(c * d[:, 0] + s * d[:, 1]) - self.half_long
        qy = np.abs(c * d[:, 1] - s * d[:, 0]) - self.half_short
        outside = np.sqrt(np.maximum(qx, 0.0) ** 2 + np.maximum(qy, 0.0) ** 2)
        return outside + np.minimum(np.maximum(qx, qy), 0.0)

    @cached_property
    def edge(self) -> np.ndarray:
        """32 points around the outline (corners included)."""
        if self.round:
            return self.centre + self.half_long * _CIRCLE
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return self.centre + (_SQUARE * [self.half_long, self.half_short]) @ np.array([[c, s], [-s, c]])

    def clearance(self, other: Outline) -> float:
        """The gap between two outlines (negative: they overlap), to within a few millimetres."""
        return float(min(other.sdf(self.edge).min(), self.sdf(other.edge).min()))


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
    held_radius: float = 0.0  # place: the held object's bounding radius (an alternative keeps it from a touch)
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
    """The planner's view of a perceived object (PlanError when the world model lacks what it needs).

    From the oriented box (``bd:oriented``) or the axis-aligned one when perceived (but a registered model
    before an axis-aligned box); else from the position and the object's model (the registered ``pose_model``, else the one catalogue kind of its ``label``: perception's
    shape library, `lpmtool.perception.shape_models`), turned by the perceived orientation; else a guess (a
    6 cm disc, the top at twice the centre's height)."""
    try:
        obj = world_model.object(object_id)
    except KeyError:
        raise PlanError(f"{object_id} is not in the world model") from None
    is_cup = _open_cup(obj)
    centre = top = half = None
    yaw, own = 0.0, None
    if obj.has("obb"):
        c, ext, rot = (np.asarray(v, float) for v in obj.get("obb"))
        corners = np.abs(rot[:2, :2]) @ (ext[:2] / 2)
        centre, top, half = c, float(c[2] + ext[2] / 2), corners
        yaw = math.atan2(rot[1, 0], rot[0, 0]) if ext[0] >= ext[1] else math.atan2(rot[1, 1], rot[0, 1])
        own = (float(max(ext[:2])) / 2, float(min(ext[:2])) / 2)
    elif obj.has("aabb") and not (obj.has("position") and obj.has("orientation") and obj.get("pose_model")):
        # (an axis-aligned box loses the yaw: a registered model, turned by its orientation, outlines better)
        lo, hi = (np.asarray(v, float) for v in obj.get("aabb"))
        centre, top, half = (lo + hi) / 2, float(hi[2]), (hi[:2] - lo[:2]) / 2
    if obj.has("position"):
        pos = np.asarray(obj.get("position"), float)
        if top is None:
            modelled = _model_footprint(obj, pos)
            if modelled is not None:
                return Footprint(id=object_id, centre=pos, is_cup=is_cup, source="model", **modelled)
            # a position only (pd:3dof rests the centre at half the height): the top is twice it
            return Footprint(id=object_id, centre=pos, top=float(2 * pos[2]), half_size=np.array([GUESS, GUESS]),
                             radius=GUESS, is_cup=is_cup, half_long=GUESS, half_short=GUESS, round=True,
                             source="guess")
        centre = pos
    if centre is None:
        raise PlanError(f"the world model has no position or box for {object_id}: nothing to plan with")
    own = own or (float(max(half)), float(min(half)))
    return Footprint(id=object_id, centre=centre, top=top, half_size=half, radius=float(np.linalg.norm(own)),
                     is_cup=is_cup, yaw=yaw, half_long=own[0], half_short=own[1])


def _open_cup(obj) -> bool:
    """A cup whose opening faces up (the grasp goes on its rim): a cup by ``pose_model`` or ``label`` and, when
    its orientation was registered, standing upright. A cup lying on its side (or upside down, in a pile) is
    taken like any object, on the top of its side (or of its bottom) over its centre: there is no rim up there."""
    if obj.get("pose_model") != "cup" and obj.get("label") != "cup":
        return False
    if obj.get("pose_model") == "cup" and obj.has("orientation"):
        from scipy.spatial.transform import Rotation

        up = Rotation.from_quat(np.asarray(obj.get("orientation"), float)).as_matrix()[2, 2]
        return bool(up > 0.9)
    return True


def _model_footprint(obj, position: np.ndarray) -> dict | None:
    """Top and outline of a positioned object from its model: the registered ``pose_model`` turned by the
    perceived ``orientation``, else the model of its ``label`` (yaw unknown: the circle around it). The scale
    is the one that rests the model's centre at the perceived height (clipped to the kind's range)."""
    from lpmtool.perception.shape_models import library

    models = library()
    kind = obj.get("pose_model") if obj.has("pose_model") else None
    rotation = None
    if kind in models and obj.has("orientation"):
        from lpmtool.rotations import quaternion_matrix

        rotation = quaternion_matrix(obj.get("orientation"))
    else:
        label = obj.get("label") if obj.has("label") else None
        kinds = [k for k, m in models.items() if label is not None and m.label == label]
        if len(kinds) != 1:
            return None
        kind = kinds[0]
    model = models[kind]
    half = np.asarray(model.extent, float) / 2
    r = np.eye(3) if rotation is None else rotation
    half_z = float(np.abs(r[2]) @ half)  # the rotated model's half height
    lo, hi = model.scale_range
    scale = float(np.clip(position[2] / half_z, lo, hi)) if half_z > 1e-6 else 1.0
    top = float(position[2] + scale * half_z)
    upright_axis = rotation is not None and abs(r[2, 2]) > 0.9
    if model.spherical or (model.axial and (rotation is None or upright_axis)):
        radius = scale * float(half[0])
        return {"top": top, "half_size": np.array([radius, radius]), "radius": radius, "yaw": 0.0,
                "half_long": radius, "half_short": radius, "round": True}
    if rotation is None:  # yaw unknown: the circle around the upright model
        radius = scale * float(np.linalg.norm(half[:2]))
        return {"top": top, "half_size": np.array([radius, radius]), "radius": radius, "yaw": 0.0,
                "half_long": radius, "half_short": radius, "round": True}
    # the two most horizontal model axes make the footprint's sides
    axes = sorted(range(3), key=lambda i: abs(r[2, i]))[:2]
    sides = [(scale * half[i] * float(np.linalg.norm(r[:2, i])), r[:2, i]) for i in axes]
    sides.sort(key=lambda t: -t[0])
    (half_long, along), (half_short, _) = sides
    yaw = math.atan2(along[1], along[0])
    aligned = np.abs(np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])) @ [half_long,
                                                                                                   half_short]
    return {"top": top, "half_size": aligned, "radius": float(math.hypot(half_long, half_short)), "yaw": yaw,
            "half_long": half_long, "half_short": half_short, "round": False}


def grasp_point(fp: Footprint) -> np.ndarray:
    """Top of the object over its centre; on the rim, on the robot's side, for an open cup."""
    point = np.array([fp.centre[0], fp.centre[1], fp.top])
    if fp.is_cup:
        point[0] -= max(0.0, float(min(fp.half_size)) - 0.004)
    return point


def _near_targets(ref: Footprint, land: Footprint, others: list[Footprint], grasp: np.ndarray, grasp_offset: float,
                  taken_yaw: float) -> list[tuple[np.ndarray, float]]:
    """Release points beside the landmark with their tool yaws, best first.

    Candidates: `NEAR_GAPS` from the landmark's outline, in 16 directions starting from the referent's own side,
    the held object's long side across the line to the landmark (then along it). Those whose outline keeps
    `CLEAR` from every other perceived outline and stays on the table come first (the nearest ring, then the
    direction), then the rest by how little they overlap. The held object was grasped with the hand along its
    long side (`pick_yaw`), so turning the tool by t turns the object's outline by t."""
    away = ref.centre[:2] - land.centre[:2]
    base = math.atan2(away[1], away[0]) if np.linalg.norm(away) > 1e-6 else math.pi
    elongated = ref.half_long > 1.25 * ref.half_short  # (for a squarer one, one yaw is as good as the other)
    landmark = land.outline()
    obstacles = [(o.outline(), o.radius) for o in others]
    # what reaches the hand's height (the landmark included): the hand keeps clear of it too
    tall = [o.outline() for o in (land, *others) if o.top > grasp_offset + ROD_LENGTH - HAND_MARGIN]
    clear_of_all, crowded = [], []
    order = [0] + [k * sign for k in range(1, 9) for sign in (1, -1)][:15]
    for ring, gap in enumerate(NEAR_GAPS):
        if len(clear_of_all) >= ENOUGH_SPOTS:
            break
        for rank, k in enumerate(order):
            a = base + k * math.pi / 8
            u = np.array([math.cos(a), math.sin(a)])
            yaws = [ref.yaw] if ref.round else [a + math.pi / 2, a] if elongated else [a + math.pi / 2]
            for turn, object_yaw in enumerate(yaws):
                dist = land.half_long + ref.half_long + gap
                for _ in range(2):  # the centre distance that leaves `gap` to the landmark's outline
                    held = ref.outline(land.centre[:2] + dist * u, object_yaw)
                    dist += gap - held.clearance(landmark)
                held = ref.outline(land.centre[:2] + dist * u, object_yaw)
                edge = held.edge
                # turning the tool from the yaw the object was taken with turns the object as much
                tool_yaw = _wrap(a) if ref.round else _wrap(taken_yaw + object_yaw - ref.yaw)
                hand = _hand(held.centre, tool_yaw)
                margin = min([_clearance_bound(held, ref.radius, o, r) for o, r in obstacles]
                             + [hand.clearance(o) for o in tall]
                             + [float(np.min(TABLE_HALF[0] - np.abs(edge[:, 0]))),
                                float(np.min(TABLE_HALF[1] - np.abs(edge[:, 1])))])
                # the grasp point (a cup's rim) goes where it lands with the object centred on the spot
                turn_by = tool_yaw - taken_yaw
                c, s = math.cos(turn_by), math.sin(turn_by)
                off = np.asarray(grasp[:2], float) - ref.centre[:2]
                point = np.array([*(held.centre + [c * off[0] - s * off[1], s * off[0] + c * off[1]]),
                                  grasp_offset + RELEASE_CLEARANCE])
                if margin >= CLEAR:
                    clear_of_all.append(((ring, rank, turn), point, tool_yaw))
                else:
                    crowded.append((-margin, point, tool_yaw))
    clear_of_all.sort(key=lambda t: t[0])
    crowded.sort(key=lambda t: t[0])
    return [(p, y) for _, p, y in clear_of_all + crowded]


def _clearance_bound(held: Outline, held_radius: float, other: Outline, other_radius: float) -> float:
    """The clearance between two outlines; for two far apart, the cheaper gap between their bounding circles
    (never more than the clearance, and far above `CLEAR` then)."""
    apart = float(np.linalg.norm(held.centre - other.centre)) - held_radius - other_radius
    return apart if apart > 2 * CLEAR else held.clearance(other)


def _hand(xy: np.ndarray, tool_yaw: float) -> Outline:
    """The Panda hand's footprint over the suction cup at `xy`."""
    return Outline(np.asarray(xy, float)[:2], tool_yaw + math.pi / 2, HAND_HALF[0], HAND_HALF[1], False)


def pick_yaw(fp: Footprint, grasp: np.ndarray, around: list[Footprint]) -> float:
    """The tool's yaw for taking an object: the 21 cm wide hand along the object's long side (over the object
    rather than its neighbours), turned in 22.5° steps away from any perceived neighbour tall enough to reach
    the hand (it is `ROD_LENGTH` above the cup) until it keeps clear of them all."""
    first = 0.0 if fp.round else fp.yaw - math.pi / 2
    tall = [o.outline() for o in around if o.top > float(grasp[2]) + ROD_LENGTH - HAND_MARGIN]
    if not tall:
        return _wrap(first)
    best, best_clear = first, -np.inf
    for k in (0, 1, -1, 2, -2, 3, -3, 4):
        yaw = first + k * math.pi / 8
        clear = min(_hand(grasp, yaw).clearance(o) for o in tall)
        if clear >= HAND_MARGIN:
            return _wrap(yaw)
        if clear > best_clear:
            best, best_clear = yaw, clear
    return _wrap(best)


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
            took = next(s for s in reversed(steps) if s.action == "pick" and s.referent == held)
            steps.append(Step("place", held, target=took.grasp + [0.0, 0.0, RELEASE_CLEARANCE],
                              carry_height=float(took.grasp[2]) + CARRY_CLEARANCE, tool_yaw=took.tool_yaw))
            held = None
        if held != ref_id:
            if 2 * ref.radius / math.sqrt(2) > MAX_GRASP_WIDTH:
                raise PlanError(f"{ref_id} is too big to grasp ({2 * float(max(ref.half_size)):.2f} m wide; the "
                                f"suction cup handles up to {MAX_GRASP_WIDTH:.2f} m)")
            if ref.top > MAX_HEIGHT:
                raise PlanError(f"{ref_id} is too tall to lift ({ref.top:.2f} m)")
            grasp = grasp_point(ref)
            around = [footprint(world_model, o.id) for o in world_model.objects if o.id != ref_id
                      and (o.has("position") or o.has("obb") or o.has("aabb"))]
            steps.append(Step("pick", ref_id, grasp=grasp, constraint=text if action == "pick" else "",
                              tool_yaw=pick_yaw(ref, grasp, around)))
            held = ref_id
        if action == "pick":
            continue
        took = next(s for s in reversed(steps) if s.action == "pick" and s.referent == ref_id)
        if land_id is not None and land_id.startswith("region:"):
            steps.append(_region_step(world_model, ref, ref_id, land_id, relation, took, text))
            held = None
            continue
        land = footprint(world_model, land_id)
        grasp = took.grasp
        offset = float(grasp[2]) - max(0.0, float(ref.centre[2]) - (ref.top - float(ref.centre[2])))
        others = [footprint(world_model, o.id) for o in world_model.objects if o.id not in (ref_id, land_id)
                  and (o.has("position") or o.has("obb") or o.has("aabb"))]
        yaw, notes = took.tool_yaw, []  # on, in: the object keeps the yaw it was taken with
        if relation == "near":
            alternatives = _near_targets(ref, land, others, grasp, offset, took.tool_yaw)
            target, yaw = alternatives[0]
        else:
            alternatives = []
            centred = land.centre[:2] + (np.asarray(grasp[:2], float) - ref.centre[:2])  # the object over the centre
            target = np.array([centred[0], centred[1], land.top + offset + RELEASE_CLEARANCE])
            if relation == "in":
                across = 2 * (ref.half_long if ref.round else math.hypot(ref.half_long, ref.half_short))
                opening = 2 * float(min(land.half_size)) - CUP_WALLS
                if across < opening:  # it fits through the rim: lowered into the cup, released halfway down
                    target[2] = IN_DEPTH * land.top + offset
                else:
                    notes.append(f"{ref_id} ({100 * across:.1f} cm across) does not fit through the "
                                 f"{100 * opening:.1f} cm opening of {land_id}: released over the rim")
        carry = CARRY_CLEARANCE + offset + max([TALLEST] + [o.top for o in others] + [land.top])
        steps.append(Step("place", ref_id, target=target, relation=relation, landmark=land_id, constraint=text,
                          carry_height=carry, alternatives=alternatives[1:], tool_yaw=yaw,
                          held_radius=ref.radius, notes=notes))
        held = None
    return steps


def region_bounds(region: str) -> tuple[float, float]:
    """(low, high) y of a region's third of the table (+y is the robot's left)."""
    third = 2 * TABLE_HALF[1] / 3
    return {"left": (TABLE_HALF[1] - third, TABLE_HALF[1]), "center": (-third / 2, third / 2),
            "right": (-TABLE_HALF[1], -TABLE_HALF[1] + third)}[region]


def _region_step(world_model, ref: Footprint, ref_id: str, land_id: str, relation: str | None, took: Step,
                 text: str) -> Step:
    """The place of `ref` at a free spot of a region (module docstring); PlanError when none is free."""
    region = land_id.split(":", 1)[1]
    lo, hi = region_bounds(region)
    grasp = took.grasp
    offset = float(grasp[2]) - max(0.0, float(ref.centre[2]) - (ref.top - float(ref.centre[2])))
    others = [footprint(world_model, o.id) for o in world_model.objects if o.id != ref_id
              and (o.has("position") or o.has("obb") or o.has("aabb"))]
    obstacles = [(o.outline(), o.radius) for o in others]
    centre = np.array([0.0, (lo + hi) / 2])
    xs = np.arange(-TABLE_HALF[0] + REGION_GRID, TABLE_HALF[0], REGION_GRID)
    ys = np.arange(lo + REGION_GRID / 2, hi, REGION_GRID)
    spots = sorted((float(np.hypot(x - centre[0], y - centre[1])), x, y) for x in xs for y in ys)
    free: list[tuple[np.ndarray, float]] = []
    off = np.asarray(grasp[:2], float) - ref.centre[:2]
    for _, x, y in spots:
        held = ref.outline(np.array([x, y]), ref.yaw)
        edge = held.edge
        inside = min(float(np.min(edge[:, 1] - lo)), float(np.min(hi - edge[:, 1])),
                     float(np.min(TABLE_HALF[0] - np.abs(edge[:, 0]))))
        if inside < REGION_MARGIN:
            continue
        if obstacles and min(_clearance_bound(held, ref.radius, o, r) for o, r in obstacles) < CLEAR:
            continue
        free.append((np.array([x + off[0], y + off[1], offset + RELEASE_CLEARANCE]), took.tool_yaw))
        if len(free) > ENOUGH_SPOTS:
            break
    if not free:
        raise PlanError(f"no free spot {'in' if relation == 'in' else 'on'} the {region} of the table for {ref_id}")
    carry = CARRY_CLEARANCE + offset + max([TALLEST] + [o.top for o in others])
    return Step("place", ref_id, target=free[0][0], relation=relation, landmark=land_id, constraint=text,
                carry_height=carry, alternatives=free[1:], tool_yaw=took.tool_yaw, held_radius=ref.radius)
