"""Keep an object whole: a fragment cut off an object, and the visible parts of an object behind another, join it.

*Fragments* (on by default, ``join_fragments``). A bottle's cap, its neck or a strip of print is cut off its
body by a depth step or by separation's boundary (a colour edge on a crease): a small candidate (fewer than
`OCCLUSION_PARAMS["fragment_pixels"]` pixels) touching a bigger one (within ``touch_px`` pixels in the image
and ``touch_gap`` in 3-D: a cap is often a depth step off its body). It is joined to the bigger one when one
catalogue model explains both (`registration.register_many` on the union, over the kinds as long as it, with
the restarts but neither the global search nor the flips: residual within ``fragment_residual``) and explains
the bigger one alone about as well (that kind, seeds and ICP only: the union's residual at most ``fragment_worse`` times the bigger's, or ``fragment_plus`` above it).
A small object touching a bigger one mostly fails: the bigger one's model placed over both misses the small
one's points. Chosen on 12 training piles (seeds 10100–10111): 7 joins, 5 right (caps and necks to their
bottles; colour over the matched candidates 0.939 -> 0.958), 2 wrong (a 231-pixel third of a sugar packet cut in
two, and a 79-pixel piece, joined to a neighbour); at 400 pixels gears and cubes were joined to cans and balls.
On the 30 benchmark piles: 19 joins, 17 right, 2 wrong (pieces of 35 and 47 pixels).

*Occluded objects* (off by default, ``join_occluded``). An object partly hidden behind a nearer one shows as
two depth components on either side of it. A pair of
candidates is joined when all of these hold:

1. they look alike: mean chromaticity within `OCCLUSION_PARAMS["chroma"]`, brightness within a factor
   ``brightness``;
2. something nearer hides what lies between them: on the image segment between their closest pixels (at most
   ``max_gap_px`` apart) every pixel belongs to a third candidate whose depth is at least ``in_front`` (m)
   nearer to the camera than the line between the two ends (open table in between: two objects);
3. one catalogue model explains them together (the model library's registration, `registration.register`, on
   the union of their points, seeded by the union's upright box): its residual is at most ``residual`` (m) and
   not above ``worse`` times the worse of the two parts registered alone. Two objects of a kind side by side
   (two blue gears) fail here: no gear is as long as both together.

Off by default (``segment(observation, {"join_occluded": 1})`` turns it on): over the 10 corpus scenes and
the 30 benchmark piles one pair passed tests 1 and 2, two orange gears lying side by side behind another
object, and test 3 joined them (a flat box model explains two coplanar discs within 3 mm: the residual scores
the points against the model, not the model's hidden surface against what hides it). A model-to-points test of
the hidden part is what it lacks.

Pairs are tried closest first; a joined candidate keeps the first candidate's id position (candidates are
renumbered in raster order of their first pixel afterwards by `segment`).
"""

from __future__ import annotations

import numpy as np

OCCLUSION_PARAMS: dict[str, float] = {
    "fragment_pixels": 270,  # candidates smaller than this may be fragments of a touching bigger one
    "touch_px": 2,           # pixels: a fragment touches a candidate within this many pixels in the image
    "touch_gap": 0.02,       # m: and within this in 3-D (a bottle's cap is often a depth step off its body)
    "fragment_worse": 1.3,   # the union's residual at most this times the bigger one's alone
    "fragment_plus": 0.0001,  # m: or at most this above it
    "fragment_residual": 0.002,  # m: and at most this (`registration.EXPLAINED_RESIDUAL`)
    "chroma": 0.05,
    "brightness": 1.5,
    "max_gap_px": 80,
    "in_front": 0.01,
    "residual": 0.003,
    "worse": 1.5,
    "min_pixels": 100,  # smaller candidates are not tried (too few points to register)
}


def _looks(candidates, owner: np.ndarray, rgb: np.ndarray) -> dict[int, tuple[np.ndarray, float]]:
    """Each candidate's mean colour as (chromaticity, brightness r + g + b), from one pass over its pixels."""
    at = np.concatenate([c.pixels for c in candidates])
    who = owner[at]
    col = np.asarray(rgb).reshape(-1, 3)[at]
    n = len(candidates)
    count = np.maximum(np.bincount(who, minlength=n), 1)
    mean = np.stack([np.bincount(who, weights=col[:, i], minlength=n) for i in range(3)], 1) / count[:, None]
    total = mean.sum(axis=1)
    return {k: (mean[k] / max(total[k], 1.0), float(total[k])) for k in range(n)}


def _closest(a: np.ndarray, b: np.ndarray, w: int) -> tuple[float, np.ndarray, np.ndarray]:
    """The closest pair (row, col) between evenly strided samples (at most ~400) of two pixel sets."""
    from scipy.spatial import cKDTree  # (imported by the pose registration anyway)

    pa = np.stack(np.divmod(a[:: max(1, len(a) // 400)], w), 1).astype(float)
    pb = np.stack(np.divmod(b[:: max(1, len(b) // 400)], w), 1).astype(float)
    d, j = cKDTree(pb).query(pa)
    i = int(np.argmin(d))
    return float(d[i]), pa[i], pb[j[i]]


def _hidden_between(pa, pb, owner: np.ndarray, depth: np.ndarray, ids: tuple[int, int], in_front: float) -> bool:
    """Every pixel strictly between `pa` and `pb` (row, col) is a third candidate's, nearer than the line."""
    n = int(np.ceil(np.abs(pb - pa).max()))
    if n < 2:
        return False  # touching pieces are separation's business, not occlusion's
    t = np.linspace(0, 1, n + 1)[1:-1]
    rc = np.rint(pa[None, :] + t[:, None] * (pb - pa)[None, :]).astype(int)
    who = owner[rc[:, 0], rc[:, 1]]
    if np.any(who < 0) or np.any((who == ids[0]) | (who == ids[1])):
        return False
    za, zb = depth[int(pa[0]), int(pa[1])], depth[int(pb[0]), int(pb[1])]
    line = za + t * (zb - za)
    return bool(np.all(depth[rc[:, 0], rc[:, 1]] < line - in_front))


def occluded_pairs(candidates, shape: tuple[int, int], rgb: np.ndarray, depth: np.ndarray,
                   params: dict[str, float] | None = None) -> list[tuple[int, int]]:
    """Index pairs of candidates that pass tests 1 and 2 (look alike, hidden between), closest first."""
    p = {**OCCLUSION_PARAMS, **(params or {})}
    h, w = shape
    owner = np.full(h * w, -1, dtype=np.int32)
    for k, c in enumerate(candidates):
        owner[c.pixels] = k
    big = [k for k, c in enumerate(candidates) if len(c.pixels) >= p["min_pixels"]]
    looks = _looks(candidates, owner, rgb)
    owner = owner.reshape(h, w)
    boxes = {}
    for k in big:
        rows, cols = np.divmod(candidates[k].pixels[[0, -1]], w)  # first and last rows (raster order)
        c = candidates[k].pixels % w
        boxes[k] = (rows[0], rows[1], int(c.min()), int(c.max()))
    pairs = []
    for x in range(len(big)):
        for y in range(x + 1, len(big)):
            i, j = big[x], big[y]
            (r0, r1, c0, c1), (s0, s1, d0, d1) = boxes[i], boxes[j]
            if max(s0 - r1, r0 - s1, d0 - c1, c0 - d1) > p["max_gap_px"]:
                continue  # the boxes alone are too far apart
            (ci, bi), (cj, bj) = looks[i], looks[j]
            if np.linalg.norm(ci - cj) > p["chroma"] or max(bi, bj) > p["brightness"] * max(min(bi, bj), 1):
                continue
            gap, pa, pb = _closest(candidates[i].pixels, candidates[j].pixels, w)
            if gap > p["max_gap_px"]:
                continue
            if _hidden_between(pa, pb, owner, depth, (i, j), p["in_front"]):
                pairs.append((gap, i, j))
    return [(i, j) for _, i, j in sorted(pairs)]


def explained_together(local_a: np.ndarray, local_b: np.ndarray, models=None,
                       params: dict[str, float] | None = None) -> bool:
    """Test 3: one catalogue model explains the union of the two parts' table-frame points."""
    from lpmtool.perception.bbox import oriented_box
    from lpmtool.perception.registration import register
    from lpmtool.perception.shape_models import library

    p = {**OCCLUSION_PARAMS, **(params or {})}
    models = models or library()
    union = np.vstack([local_a, local_b])
    box = oriented_box(union)
    kinds = _kinds_as_long_as(union, models)  # only kinds that can be as long as the two parts together
    if not kinds:
        return False
    together = register(union, box, kinds, models).residual
    if together > p["residual"]:
        return False
    alone = max(register(pts, oriented_box(pts), kinds, models).residual for pts in (local_a, local_b))
    return together <= p["worse"] * max(alone, 1e-4)


def touching_fragments(candidates, shape: tuple[int, int], params: dict[str, float] | None = None
                       ) -> list[tuple[int, int]]:
    """``(fragment, bigger)`` index pairs: a candidate under ``fragment_pixels`` and a bigger candidate that it
    touches (within ``touch_px`` in the image, ``touch_gap`` in 3-D); smallest fragment first, and for each
    fragment the biggest candidate first."""
    import cv2
    from scipy.spatial import cKDTree

    p = {**OCCLUSION_PARAMS, **(params or {})}
    h, w = shape
    owner = np.full(h * w, -1, dtype=np.int32)
    for k, c in enumerate(candidates):
        owner[c.pixels] = k
    reach = 2 * int(p["touch_px"]) + 1
    kernel = np.ones((reach, reach), np.uint8)
    pairs = []
    for k in sorted(range(len(candidates)), key=lambda i: len(candidates[i].pixels)):
        small = candidates[k]
        if len(small.pixels) >= p["fragment_pixels"]:
            break
        rows, cols = np.divmod(small.pixels, w)
        r0, r1 = max(int(rows.min()) - reach, 0), min(int(rows.max()) + reach + 1, h)
        c0, c1 = max(int(cols.min()) - reach, 0), min(int(cols.max()) + reach + 1, w)
        patch = np.zeros((r1 - r0, c1 - c0), np.uint8)
        patch[rows - r0, cols - c0] = 1
        ring = cv2.dilate(patch, kernel).astype(bool)
        near = owner.reshape(h, w)[r0:r1, c0:c1][ring]
        sample = small.local[:: max(1, len(small.pixels) // 100)]
        around = [int(j) for j in np.unique(near[(near >= 0) & (near != k)])
                  if len(candidates[j].pixels) > len(small.pixels)]
        for j in sorted(around, key=lambda i: -len(candidates[i].pixels)):
            if cKDTree(candidates[j].local).query(sample)[0].min() <= p["touch_gap"]:
                pairs.append((k, j))
    return pairs


def explains_fragment(bigger: np.ndarray, fragment: np.ndarray, models=None,
                      params: dict[str, float] | None = None) -> bool:
    """Does a catalogue model that explains the `bigger` points explain them with the `fragment` too (module
    docstring)? Table-frame points: the union registered over the kinds as long as it, then the bigger alone
    with the union's kind."""
    from lpmtool.perception.bbox import oriented_box
    from lpmtool.perception.registration import register_many
    from lpmtool.perception.shape_models import library

    p = {**OCCLUSION_PARAMS, **(params or {})}
    models = models or library()
    union = np.vstack([bigger, fragment])
    kinds = _kinds_as_long_as(union, models)
    if not kinds:
        return False
    # seeds, ICP and the restarts of poor fits: no global search nor flips (a residual is all the test reads)
    steps = {"restart": True, "global_search": False, "flips": False}
    together = register_many([(union, oriented_box(union), kinds, ())], models, **steps)[0]
    if together.residual > p["fragment_residual"]:
        return False
    alone = register_many([(bigger, oriented_box(bigger), [together.kind], ())], models,
                          **{**steps, "restart": False})[0].residual
    r = together.residual
    return r <= max(p["fragment_worse"] * alone, alone + p["fragment_plus"])


def _kinds_as_long_as(points: np.ndarray, models) -> list[str]:
    """The catalogue kinds that can be as long as the points' upright box (90% of its longest side)."""
    from lpmtool.perception.bbox import oriented_box

    longest = float(np.max(oriented_box(points).extent))
    return sorted(k for k, m in models.items() if float(np.max(m.extent)) * m.scale_range[1] >= 0.9 * longest)


def join_parts(candidates: list, shape: tuple[int, int], rgb: np.ndarray, depth: np.ndarray,
               params: dict[str, float] | None = None, *, fragments: bool = True, occluded: bool = False
               ) -> list | None:
    """The pixels of `candidates` with fragments joined to the candidate they belong to (`fragments`) and the
    parts of occluded objects joined (`occluded`: tests 1–3), one sorted pixel array per group, in the order of
    their first pixel; a candidate joined with none is its own group. ``None`` when nothing joins."""
    group = list(range(len(candidates)))

    def root(k: int) -> int:
        while group[k] != k:
            k = group[k]
        return k

    joined = False
    if fragments:
        placed: set[int] = set()  # a fragment joins one candidate, the biggest that explains it
        for k, j in touching_fragments(candidates, shape, params):
            rk, rj = root(k), root(j)
            if k in placed or rk == rj:
                continue
            if explains_fragment(candidates[j].local, candidates[k].local, params=params):
                group[max(rk, rj)] = min(rk, rj)
                placed.add(k)
                joined = True
    if occluded:
        joined |= _join_occluded(candidates, shape, rgb, depth, params, group, root)
    if not joined:
        return None
    members: dict[int, list[int]] = {}
    for k in range(len(candidates)):
        members.setdefault(root(k), []).append(k)
    out = [np.sort(np.concatenate([candidates[k].pixels for k in ks])) for ks in members.values()]
    return sorted(out, key=lambda px: int(px[0]))


def _join_occluded(candidates: list, shape: tuple[int, int], rgb: np.ndarray, depth: np.ndarray,
                   params: dict[str, float] | None, group: list[int], root) -> bool:
    """In place in `group` (a union-find over the candidates): join the occluded pairs that pass tests 1–3."""
    pairs = occluded_pairs(candidates, shape, rgb, depth, params)

    def root(k: int) -> int:
        while group[k] != k:
            k = group[k]
        return k

    joined = False
    for i, j in pairs:
        ri, rj = root(i), root(j)
        if ri == rj:
            continue
        if explained_together(candidates[i].local, candidates[j].local, params=params):
            group[max(ri, rj)] = min(ri, rj)
            joined = True
    return joined


#: m: a pixel next to a candidate's edge this much nearer the camera than the candidate there hides it
HIDING_STEP = 0.01
#: share of a candidate's edge that hides it (or the image border cuts) above which it counts as partly seen
PARTLY_SEEN = 0.2


def partly_seen(pixels: np.ndarray, depth: np.ndarray) -> bool:
    """Whether the camera saw only part of a candidate (flat pixel indices into `depth`, z-depth in metres): more
    than `PARTLY_SEEN` of its edge (pairs of 4-neighbours, one inside, one outside) is the image's border or a
    surface `HIDING_STEP` nearer than the candidate beside it, an object in front. Computed on the candidate's
    box and a one-pixel margin, so it costs what the candidate's size does."""
    h, w = depth.shape[:2]
    rows, cols = np.divmod(np.asarray(pixels), w)
    if not len(rows):
        return False
    r0, c0 = rows.min() - 1, cols.min() - 1
    inside = np.zeros((rows.max() - r0 + 2, cols.max() - c0 + 2), bool)  # the box, a pixel of margin round it
    inside[rows - r0, cols - c0] = True
    window = np.full(inside.shape, np.nan)  # outside the image: NaN, the border
    rr, cc = slice(max(r0, 0), min(r0 + inside.shape[0], h)), slice(max(c0, 0), min(c0 + inside.shape[1], w))
    window[rr.start - r0:rr.stop - r0, cc.start - c0:cc.stop - c0] = depth[rr, cc]
    z = np.where(np.isfinite(window) & (window > 0), window, np.inf)
    border = np.zeros(inside.shape, bool)
    border[rr.start - r0:rr.stop - r0, cc.start - c0:cc.stop - c0] = True
    border = ~border
    edges = hiding = 0
    for here, there in (((slice(None), slice(None, -1)), (slice(None), slice(1, None))),
                        ((slice(None, -1), slice(None)), (slice(1, None), slice(None)))):
        for a_, b_ in ((here, there), (there, here)):  # the candidate's pixel at a_, its neighbour at b_
            edge = inside[a_] & ~inside[b_]
            edges += int(edge.sum())
            hiding += int((edge & (border[b_] | (z[b_] < z[a_] - HIDING_STEP))).sum())
    return edges > 0 and hiding / edges > PARTLY_SEEN
