"""h2sl's grounding families as one lpmtool `SymbolSpace` per world.

A world's candidates (the names are those of `lpmtool.h2sl.reader.symbol_name`, so gold and candidates compare
as strings):

- ``object:<id>`` for every world object;
- ``container:<row|column|group>{ids}``: h2sl's DCG enumerates every subset of the blocks (2^n × 3); here the
  sets are those the world's geometry offers: all the blocks, the robot's hands, for each direction (left,
  right, near, far) the k most extreme blocks, k = 2..n, and the world's lines (`lines`: the rows and columns
  its blocks stand in) with the runs at either end of each line ("the two nearest blocks in the column");
  measured: all of the corpus's 694 gold containers (684 without the lines);
- constants: ``spatial_relation``, ``index``, ``number``, ``object_type``, ``container_type``, ``object_color``,
  ``object_property`` (type + relation + index), ``abstract_container`` (type + number), ``region_abstract_container``
  (relation + type + number), ``region`` (a relation of each table), ``region_container`` (a relation of the
  robot's hands), and ``constraint:inside`` (each block in each hand).

Attributes (all strings, slot-prefixed so that values of different families never collide): ``kind``, ``rel``,
``idx``, ``num``, ``ctype``, ``otype``, ``size`` (``num:k`` of a container: it matches a child's number),
``set`` (a container's object set: two containers of different types over the same objects match), ``shape``
(whether the set's spread is that of a row, a column or neither), ``fits`` (the type agrees with the shape),
``scope`` (a container of every block, of the robot's hands, or of some blocks) and ``line`` (the set is one of
the world's lines, a run at one end of one, or neither; with the line's orientation and whether it agrees with
the container's type).

Frames (h2sl's world frame): x points away from the robot, y to the robot's left (its left hand has the larger y).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import connected_components

from lpmtool.dcg.space import SymbolSpace
from lpmtool.h2sl.conventions import joint_tables
from lpmtool.world_model import WorldModel

RELATIONS = ("left", "right", "front", "back", "near", "far", "center", "side", "na")
#: relation -> (measure, sign): the order "most <relation> first" sorts by -sign * measure, the measure being the
#: y coordinate (left–right) or the distance from the robot (its base at the origin: near–far). Measured on the
#: corpus's one-word superlatives ("the farthest block"): distance agrees with 12 of 16 "far" and 7 of 7 "near"
#: groundings, the x coordinate with 6 and 7.
DIRECTIONS = {"left": ("y", 1.0), "right": ("y", -1.0), "far": ("distance", 1.0), "near": ("distance", -1.0)}
CONTAINER_TYPES = ("row", "column", "group")
MAX_INDEX = 5
MAX_NUMBER = 12
OBJECT_TYPE = "block"

#: a line (`lines`): blocks whose perpendicular coordinates differ by less than LINE_WIDTH, chained by steps
#: shorter than LINE_STEP (metres); a group (`clusters`): blocks chained by steps shorter than GROUP_STEP. h2sl's
#: shape feature uses 0.1 and 0.25. These are the values under which every gold row of the corpus is a row line
#: and every gold column a column line or a run of one (over the corpus's 694 gold containers: 111 of 111 rows,
#: 59 with LINE_STEP 0.30, which left the rows whose neighbours stand more than 0.30 m apart, spread across the
#: table, no line; 48 + 5 of 53 columns, 17 with h2sl's values), a choice of symbol generation, not a learned
#: weight. A group keeps the shorter step: blocks that stand together, not a row's spaced blocks.
LINE_WIDTH = 0.15
LINE_STEP = 0.40
GROUP_STEP = 0.30

ATTRIBUTES = ("kind", "rel", "idx", "num", "ctype", "otype", "size", "set", "shape", "fits", "scope", "line")
TOKEN_ATTRIBUTES = ("kind", "rel", "idx", "num", "ctype", "otype", "size", "shape", "fits", "scope", "line")
MATCH_PAIRS = (("name", "name"), ("kind", "kind"), ("set", "set"), ("ctype", "ctype"), ("rel", "rel"),
               ("idx", "idx"), ("num", "num"), ("size", "num"), ("num", "size"))
VALUE_SLOTS = ("rel", "idx", "num", "ctype")


@dataclass
class WorldGeometry:
    """What the context tokens read of a world: object ids, xy positions, which are blocks and hands."""

    ids: list[str]
    xy: np.ndarray  # (n, 2)
    blocks: np.ndarray  # indices of the blocks
    hands: np.ndarray  # indices of the robot's hands

    def order(self, members: np.ndarray, relation: str) -> np.ndarray:
        """`members` (object indices) most-`relation` first (stable: ties by id order). ``center``: nearest to
        the members' centroid first."""
        if relation == "center":
            key = np.linalg.norm(self.xy[members] - self.xy[members].mean(axis=0), axis=1)
        else:
            measure, sign = DIRECTIONS[relation]
            values = self.xy[members, 1] if measure == "y" else np.linalg.norm(self.xy[members], axis=1)
            key = -sign * values
        return members[np.argsort(key, kind="stable")]


def geometry(world: WorldModel, types: dict[str, str]) -> WorldGeometry:
    ids = [o.id for o in world.objects]
    xy = np.array([o.properties["position"][:2] for o in world.objects], dtype=float).reshape(-1, 2)
    blocks = np.array([i for i, o in enumerate(ids) if types.get(o) == OBJECT_TYPE], dtype=np.int64)
    hands = np.array([i for i, o in enumerate(ids) if types.get(o) == "robot"], dtype=np.int64)
    return WorldGeometry(ids=ids, xy=xy, blocks=blocks, hands=hands)


def container_name(ctype: str, ids: list[str]) -> str:
    return f"container:{ctype}{{{','.join(sorted(ids))}}}"


def _shape(xy: np.ndarray) -> str:
    """``row`` when the set spreads along y (left–right) at least twice as much as along x, ``column`` the
    other way, ``blob`` otherwise (and for a single object)."""
    if len(xy) < 2:
        return "blob"
    ext = xy.max(axis=0) - xy.min(axis=0)
    if ext[1] >= 2 * ext[0]:
        return "row"
    if ext[0] >= 2 * ext[1]:
        return "column"
    return "blob"


def lines(geo: WorldGeometry) -> dict[tuple[int, ...], str]:
    """The world's lines of blocks: object sets (sorted index tuples) -> ``row`` or ``column``.

    A row runs left–right (along y) at one distance from the robot: blocks whose x differ by less than
    `LINE_WIDTH`, linked when one is within `LINE_STEP` of the other; a line is a connected set of at least two
    such blocks. A column is the same along x. (h2sl's `Feature_Container_Shape_Abstract_Container` tests
    membership of a row the same way, per candidate; here the lines are found once, as symbols.)"""
    out: dict[tuple[int, ...], str] = {}
    b = geo.blocks
    if b.size < 2:
        return out
    xy = geo.xy[b]
    close = np.linalg.norm(xy[:, None] - xy[None], axis=2) < LINE_STEP
    for ctype, perp in (("row", 0), ("column", 1)):
        linked = close & (np.abs(xy[:, None, perp] - xy[None, :, perp]) < LINE_WIDTH)
        _, label = connected_components(linked, directed=False)
        for c in np.unique(label):
            members = b[label == c]
            if members.size >= 2:
                out.setdefault(tuple(sorted(members.tolist())), ctype)
    return out


def clusters(geo: WorldGeometry) -> list[tuple[int, ...]]:
    """The world's groups of blocks: the connected sets of at least two blocks, each within `GROUP_STEP` of
    another ("the group of eight blocks": eight blocks together, two apart)."""
    b = geo.blocks
    if b.size < 2:
        return []
    xy = geo.xy[b]
    _, label = connected_components(np.linalg.norm(xy[:, None] - xy[None], axis=2) < GROUP_STEP, directed=False)
    return [tuple(sorted(b[label == c].tolist())) for c in np.unique(label) if (label == c).sum() >= 2]


def line_runs(geo: WorldGeometry, line: tuple[int, ...], ctype: str) -> list[tuple[int, ...]]:
    """The runs at either end of a line: its k first blocks along the line's axis from one end or the other,
    k = 2 .. size - 1 ("the two nearest blocks in the column", "the three blocks on the left of the row")."""
    members = np.array(line, dtype=np.int64)
    along = geo.xy[members, 1 if ctype == "row" else 0]
    order = members[np.argsort(along, kind="stable")]
    runs = []
    for k in range(2, len(order)):
        runs.append(tuple(sorted(order[:k].tolist())))
        runs.append(tuple(sorted(order[-k:].tolist())))
    return runs


def candidate_sets(geo: WorldGeometry, found: dict[tuple[int, ...], str] | None = None,
                   groups: list[tuple[int, ...]] | None = None) -> list[tuple[int, ...]]:
    """The object sets (index tuples, sorted) containers range over, in a fixed order."""
    out: dict[tuple[int, ...], None] = {}
    if geo.blocks.size:
        out[tuple(sorted(geo.blocks.tolist()))] = None
    if geo.hands.size:
        out[tuple(sorted(geo.hands.tolist()))] = None
    for rel in DIRECTIONS:
        order = geo.order(geo.blocks, rel)
        for k in range(2, len(order) + 1):
            out.setdefault(tuple(sorted(order[:k].tolist())), None)
    for line, ctype in (lines(geo) if found is None else found).items():
        out.setdefault(line, None)
        for run in line_runs(geo, line, ctype):
            out.setdefault(run, None)
    for group in clusters(geo) if groups is None else groups:
        out.setdefault(group, None)
    return list(out)


def line_values(geo: WorldGeometry, found: dict[tuple[int, ...], str] | None = None) -> dict[tuple[int, ...], str]:
    """Each line's set -> ``row``/``column`` and each run's -> ``run-row``/``run-column`` (a line wins over a run
    of another line with the same blocks)."""
    found = lines(geo) if found is None else found
    out: dict[tuple[int, ...], str] = {}
    for line, ctype in found.items():
        for run in line_runs(geo, line, ctype):
            out.setdefault(run, f"run-{ctype}")
    out.update(found)
    return out


def world_space(world: WorldModel, types: dict[str, str]) -> SymbolSpace:
    """Every candidate grounding of h2sl's families in one world."""
    geo = geometry(world, types)
    rows: list[dict[str, str | None]] = []
    names: list[str] = []
    members: list[tuple[int, ...]] = []

    def add(name: str, members_of: tuple[int, ...] = (), **attrs: str | None) -> None:
        names.append(name)
        rows.append(attrs)
        members.append(members_of)

    for i, oid in enumerate(geo.ids):
        add(f"object:{oid}", (i,), kind="object", otype=f"otype:{types.get(oid, 'na')}")
    hands = [geo.ids[i] for i in geo.hands]
    every_block, both_hands = tuple(sorted(geo.blocks.tolist())), tuple(sorted(geo.hands.tolist()))
    found, groups = lines(geo), clusters(geo)  # (once: the sets and the line tokens read them)
    in_line = line_values(geo, found)
    for s in candidate_sets(geo, found, groups):
        scope = "scope:blocks" if s == every_block else "scope:hands" if s == both_hands else "scope:some"
        ids = [geo.ids[i] for i in s]
        shape = _shape(geo.xy[list(s)])
        key = "set:" + ",".join(sorted(ids))
        line = in_line.get(s, "no")
        for ctype in CONTAINER_TYPES:
            agrees = "yes" if line.endswith(ctype) else "no"
            add(container_name(ctype, ids), s, kind="container", ctype=f"ctype:{ctype}", size=f"num:{len(s)}",
                set=key, shape=f"shape:{shape}", fits="fits:yes" if shape == ctype else "fits:no", scope=scope,
                line=f"line:{line},{agrees}")
    for rel in RELATIONS:
        add(f"spatial_relation:{rel}", kind="spatial_relation", rel=f"rel:{rel}")
    for k in range(1, MAX_INDEX + 1):
        add(f"index:{k}", kind="index", idx=f"idx:{k}")
    for n in range(1, MAX_NUMBER + 1):
        add(f"number:{n}", kind="number", num=f"num:{n}")
    add(f"object_type:{OBJECT_TYPE}", kind="object_type", otype=f"otype:{OBJECT_TYPE}")
    add("object_color:na", kind="object_color")
    for ctype in CONTAINER_TYPES:
        add(f"container_type:{ctype}", kind="container_type", ctype=f"ctype:{ctype}")
    for rel in RELATIONS:
        for k in range(1, MAX_INDEX + 1):
            add(f"object_property:{OBJECT_TYPE},{rel},{k}", kind="object_property", rel=f"rel:{rel}",
                idx=f"idx:{k}", otype=f"otype:{OBJECT_TYPE}")
    for n in range(1, MAX_NUMBER + 1):
        add(f"abstract_container:{OBJECT_TYPE},{n},1,na", kind="abstract_container", num=f"num:{n}",
            otype=f"otype:{OBJECT_TYPE}")
        for rel in RELATIONS:
            add(f"region_abstract_container:{rel},{OBJECT_TYPE},{n},1,na", kind="region_abstract_container",
                rel=f"rel:{rel}", num=f"num:{n}", otype=f"otype:{OBJECT_TYPE}")
    tables = [oid for oid in geo.ids if types.get(oid) == "table"]
    for rel in RELATIONS:
        for t in tables:
            add(f"region:{rel},{t}", kind="region", rel=f"rel:{rel}")
        if hands:
            add(f"region_container:{rel}[{container_name('group', hands)}]", tuple(geo.hands.tolist()),
                kind="region_container", rel=f"rel:{rel}")
    for b in geo.blocks:
        for h in hands:
            add(f"constraint:inside,{geo.ids[b]},{h},na", (int(b),), kind="constraint")
    attributes = {"name": names, **{a: [r.get(a) for r in rows] for a in ATTRIBUTES}}
    kinds = np.array([r["kind"] for r in rows])
    container_rows = np.flatnonzero(kinds == "container")
    membership = np.zeros((len(container_rows), len(geo.ids)), dtype=bool)
    set_rows: dict[tuple[int, ...], list[int]] = {}
    for j, row in enumerate(container_rows.tolist()):
        membership[j, list(members[row])] = True
        set_rows.setdefault(members[row], []).append(row)
    line_rows: dict[str, list[int]] = {}
    group_set = set(groups)
    for row in container_rows.tolist():  # a container whose type is the shape its blocks form: line or group
        ctype = rows[row]["ctype"][6:]
        if in_line.get(members[row]) == ctype or (ctype == "group" and members[row] in group_set):
            line_rows.setdefault(ctype, []).append(row)
    extra = {"geometry": geo, "members": members, "joint": joint_tables(kinds, members, frozenset(geo.blocks.tolist())), "sizes": np.array([len(m) for m in members]),
             "line_rows": {t: np.array(r, dtype=np.int64) for t, r in line_rows.items()}, "kinds": kinds, "object_rows": np.flatnonzero(kinds == "object"),
             "container_rows": container_rows, "membership": membership, "set_rows": set_rows,
             "slot_values": {slot: np.array([r.get(slot) or "" for r in rows]) for slot in ("rel", "idx", "num", "ctype")}}
    return SymbolSpace(names=names, attributes=attributes, token_attributes=TOKEN_ATTRIBUTES,
                       match_pairs=MATCH_PAIRS, value_slots=VALUE_SLOTS, extra=extra)
