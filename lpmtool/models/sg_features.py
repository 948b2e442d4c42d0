"""World-model features of the symbol grounding model, vectorised over the objects of a world model.

Everything here is computed with numpy on per-object arrays; candidate rows (objects, picks, places) gather
from them by argument index. Nothing loops over candidates in Python, so the cost of a phrase grows with the
size of the symbol space (places are quadratic in the objects) -- the effect the paper measures on Υ vs Υ*.
"""

from __future__ import annotations

import numpy as np

from lpmtool.dcg.hashing import PAD, token
from lpmtool.world_model import WorldModel

PROPERTIES = ("color", "geometry", "label", "region")
#: order directions: (name, coordinate key, largest first?) -- robot frame: +y left, +x away from the robot
DIRECTIONS = (("left", "y", True), ("right", "y", False), ("near", "x", False), ("far", "x", True),
              ("big", "size", True), ("small", "size", False))
#: groups of objects an order is taken among: all, or the objects sharing these perceived properties
STATIC_GROUPS = (("all", ()), ("color", ("color",)), ("geometry", ("geometry",)), ("label", ("label",)),
                 ("color+geometry", ("color", "geometry")), ("color+label", ("color", "label")))
DISTANCE_BINS = (0.08, 0.15, 0.3)


def object_arrays(world_model: WorldModel) -> dict[str, np.ndarray]:
    """Per-object coordinates (NaN when not perceived) and property hashes (0 when not computed)."""
    n = len(world_model.objects)
    xyz = np.full((n, 3), np.nan)
    lo = np.full((n, 3), np.nan)
    hi = np.full((n, 3), np.nan)
    size = np.full(n, np.nan)
    props = {p: np.zeros(n, dtype=np.uint64) for p in PROPERTIES}
    for i, o in enumerate(world_model.objects):
        if o.has("position"):
            xyz[i] = np.asarray(o.get("position"), dtype=float)[:3]
        elif o.has("obb"):
            xyz[i] = np.asarray(o.get("obb")[0], dtype=float)
        elif o.has("aabb"):
            a, b = (np.asarray(v, dtype=float) for v in o.get("aabb"))
            xyz[i] = (a + b) / 2
        if o.has("aabb"):
            lo[i], hi[i] = (np.asarray(v, dtype=float) for v in o.get("aabb"))
        elif o.has("obb"):
            c, ext, rot = (np.asarray(v, dtype=float) for v in o.get("obb"))
            half = np.abs(rot.reshape(3, 3)) @ (ext / 2)
            lo[i], hi[i] = c - half, c + half
        s = o.size
        if s is not None:
            size[i] = s
        for p in PROPERTIES:
            v = o.get(p)
            if v is not None:
                props[p][i] = token(str(v))
    return {"x": xyz[:, 0], "y": xyz[:, 1], "size": size, "lo": lo, "hi": hi, **props}


def extremes(values: np.ndarray, groups: np.ndarray, members: np.ndarray, largest: bool) -> np.ndarray:
    """Mask of the objects that are the extreme (largest or smallest value) of their group among `members`.

    Objects with an unknown value (NaN), outside `members` or alone in their group are never extreme.
    """
    n = values.size
    out = np.zeros(n, dtype=bool)
    valid = members & ~np.isnan(values)
    if not valid.any():
        return out
    # Being the extreme of a group of one says nothing: such objects are not marked.
    sizes = np.bincount(groups[valid], minlength=int(groups.max()) + 1)
    valid &= sizes[groups] >= 2
    key = np.where(valid, values if largest else -values, -np.inf)
    order = np.lexsort((np.arange(n)[::-1], key, groups))  # ties: the lower index wins (deterministic)
    g = groups[order]
    last = np.r_[g[1:] != g[:-1], True]
    winners = order[last]
    out[winners[valid[winners]]] = True
    return out


def group_codes(arrays: dict[str, np.ndarray], props: tuple[str, ...], n: int) -> np.ndarray:
    """One integer per object identifying its combination of perceived values of `props` (unknown = own value)."""
    if not props:
        return np.zeros(n, dtype=np.int64)
    stacked = np.stack([arrays[p] for p in props], axis=1)
    _, codes = np.unique(stacked, axis=0, return_inverse=True)
    return codes.ravel().astype(np.int64)


def static_object_tokens(arrays: dict[str, np.ndarray], n: int) -> np.ndarray:
    """(n, k) tokens that depend on the world model only: order among objects sharing perceived properties,
    properties an adaptive world model did not compute."""
    cols = []
    everyone = np.ones(n, dtype=bool)
    for gname, props in STATIC_GROUPS:
        codes = group_codes(arrays, props, n)
        for dname, key, largest in DIRECTIONS:
            hit = extremes(arrays[key], codes, everyone, largest)
            cols.append(np.where(hit, np.uint64(token(f"o:ex:{dname}:{gname}")), PAD))
    for p in PROPERTIES:
        cols.append(np.where(arrays[p] == PAD, np.uint64(token(f"o:{p}:unknown")), PAD))
    for key in ("y", "size"):
        cols.append(np.where(np.isnan(arrays[key]), np.uint64(token(f"o:{key}:unknown")), PAD))
    return np.stack(cols, axis=1).astype(np.uint64)


def pair_tokens(arrays: dict[str, np.ndarray], a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(m, 2) tokens of the current spatial relation between place arguments a and b: distance bin, a inside
    or on top of b's box."""
    dx = arrays["x"][a] - arrays["x"][b]
    dy = arrays["y"][a] - arrays["y"][b]
    dist = np.hypot(dx, dy)
    bins = np.digitize(np.nan_to_num(dist, nan=np.inf), DISTANCE_BINS)
    dist_tok = np.array([token(f"pair:dist{i}") for i in range(len(DISTANCE_BINS) + 1)], dtype=np.uint64)[bins]
    dist_tok = np.where(np.isnan(dist), np.uint64(token("pair:dist?")), dist_tok)
    lo, hi = arrays["lo"], arrays["hi"]
    inside_xy = np.all((lo[a, :2] >= lo[b, :2] - 0.01) & (hi[a, :2] <= hi[b, :2] + 0.01), axis=1)
    above = lo[a, 2] >= hi[b, 2] - 0.02
    rel = np.where(inside_xy & above, np.uint64(token("pair:on")),
                   np.where(inside_xy, np.uint64(token("pair:in")), PAD))
    return np.stack([dist_tok, rel], axis=1).astype(np.uint64)
