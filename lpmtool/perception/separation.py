"""Separate touching objects inside one depth-connected component: colour edges that lie on concave creases.

Depth links (`clustering.components`) join everything whose surfaces meet without a depth step: two objects that
touch in a pile are one component. Where two objects touch, the surface seen by the camera folds *away* from
it (a concave crease: the contact line lies behind the chord between points on either side) and, for objects
of different colours, the colour changes there. Neither alone is an object boundary: a box's print changes
colour on a flat face, a cup's inside meets its bottom in a concave corner of one colour. Both together are.

A pixel is a *boundary* pixel when, along its row or its column, the pixels `SEPARATION_PARAMS["reach"]` steps
to either side

- differ in chromaticity (r, g, b divided by their sum; shading changes brightness, not chromaticity) by more
  than ``chroma``, or in brightness by more than a factor ``brightness`` where one side is nearly grey (a white
  object against a coloured one is told by chromaticity, white against grey by brightness), and
- have 3-D points whose chord passes more than ``concavity`` (m) in front of the pixel's own point (measured
  along its viewing ray), i.e. the surface is concave there, or have a *depth step* at the pixel: the 3-D gap to its next pixel along the row or column exceeds the
  gaps on either side of it by more than ``jump`` (1.5 mm; `_neighbour_jump`). An object resting against or in
  front of another a few millimetres off is linked by depth (the link distance is 12 mm), but the gap at its
  silhouette stands out against the pixel spacing on both sides, which neither a face seen at a grazing angle
  (its pixels all spaced alike) nor a box's edge between a steep and a flat face (the gap changes once, and
  stays) does.

A pixel is also a boundary pixel, whatever the colours, when it lies more than ``crease`` (5 mm) behind that
chord: a deep crease (a gear leaning on a cube of its colour). Objects have such creases inside them only where
the surface folds inwards by more than that over 3 pixels, which no catalogue object shows standing on a table
(the open cups' insides stay above it; the corpus scenes are unchanged, test).

The boundary is grown by ``seal`` pixel (4-neighbours, within the candidates): the two tests fail here and there
along a contact (a shaded pixel, a print of the other object's colour), and a one-pixel gap in the boundary is
enough to join two objects again. (The seal and the depth step are for exact renders: on a sensor's frame, where
`segment` smooths the depth, it turns both off. Noise scatters boundary pixels over single objects, and growing
them closed cuts through them: on the 10 corpus scenes under the RealSense model 2 -> 7 split; and the noise fakes
steps of a few millimetres. Thresholds scaled to the measured noise would be the next step.) The component is then relabelled without its boundary pixels (4-connected,
within the original component); pieces of
fewer than ``min_piece`` pixels go back to the biggest piece of their component (a boundary band can chip a
corner off an object), and the boundary pixels then take the label of a 4-neighbour of the same component
(a few passes). A component with no boundary pixels, or whose boundary separates nothing bigger than
``min_piece``, keeps exactly its pixels: objects standing apart (the tidy scenes) come out unchanged.

Settings chosen on 12 training piles (seeds 10100–10111, 227 objects): merged 15 -> 2 (jump and seal both
needed: jump alone 10, seal alone 3), split 6 unchanged; the corpus scenes pixel for pixel unchanged (a
larger seal, or concavity 2 mm, changes them).
"""

from __future__ import annotations

import numpy as np

SEPARATION_PARAMS: dict[str, float] = {
    "reach": 3,             # pixels to either side of the tested pixel
    "chroma": 0.07,         # chromaticity distance (L2 on r, g, b / (r + g + b)) of a colour edge
    "brightness": 1.6,      # brightness ratio of a colour edge where one side is grey
    "grey": 0.04,           # a side is grey when its chromaticity is this close to (1/3, 1/3, 1/3)
    "dark": 60,             # pixels darker than this (r + g + b) carry no usable colour
    "concavity": 0.0025,   # m: the chord passes at least this far in front of the pixel's point
    "step": 1.0,           # m: a depth step this big between the two sides, with a colour edge, is a boundary
    "jump": 0.0015,        # m: a gap to a neighbour this much wider than the gaps beside it (a depth step
                           # under the link distance), with a colour edge, is a boundary (1 m: never)
    "crease": 0.005,       # m: so far behind the chord, a crease is a boundary whatever the colours (1 m: never)
    "seal": 1,              # the boundary grown by this many pixels (4-neighbours) before the pieces are cut
    "min_piece": 150,       # pixels: smaller pieces are chips of a bigger object, not objects
    "attach_passes": 8,     # passes that give the boundary pixels a neighbour's label
}


def boundary_pixels(depth: np.ndarray, rgb: np.ndarray, camera, region: tuple[int, int, int, int],
                    valid: np.ndarray, params: dict[str, float] | None = None) -> np.ndarray:
    """Boolean mask (of the region ``(r0, r1, c0, c1)``) of the boundary pixels among `valid` (the region's
    candidate pixels). The colour test runs on the whole region (two chromaticity planes), the concavity test
    on the colour-edge pixels only."""
    p = {**SEPARATION_PARAMS, **(params or {})}
    r0, r1, c0, c1 = region
    s = int(p["reach"])
    z = np.asarray(depth, dtype=np.float32)[r0:r1, c0:c1]
    col = np.asarray(rgb)[r0:r1, c0:c1]
    red, green, blue = (col[..., i].astype(np.float32) for i in range(3))
    total = red + green + blue
    inv = 1.0 / np.maximum(total, np.float32(1.0))
    cr, cg = red * inv, green * inv
    third = np.float32(1 / 3)
    grey = (cr - third) ** 2 + (cg - third) ** 2 + (third - (1 - cr - cg)) ** 2 < np.float32(p["grey"] ** 2)
    with np.errstate(invalid="ignore"):
        ok = valid & (total >= p["dark"]) & (z > 0)
    out = np.zeros(z.shape, dtype=bool)
    k = np.asarray(camera.intrinsics, dtype=np.float64)
    width = c1 - c0
    flat_z = z.ravel()
    chroma2, ratio = np.float32(p["chroma"] ** 2), np.float32(p["brightness"])
    for axis in (0, 1):
        n = z.shape[axis]
        if n <= 2 * s:
            continue
        lo, mid, hi = ([slice(None), slice(None)] for _ in range(3))
        lo[axis], mid[axis], hi[axis] = slice(0, n - 2 * s), slice(s, n - s), slice(2 * s, n)
        lo, mid, hi = tuple(lo), tuple(mid), tuple(hi)
        dr, dg = cr[lo] - cr[hi], cg[lo] - cg[hi]
        edge = dr * dr + dg * dg + (dr + dg) ** 2 > chroma2
        t_lo, t_hi = total[lo], total[hi]
        edge |= (grey[lo] | grey[hi]) & ((t_lo > ratio * t_hi) | (t_hi > ratio * t_lo))
        both = ok[lo] & ok[mid] & ok[hi]
        edge &= both
        colour = edge
        if p["crease"] < 1.0:
            edge = both  # every pixel is tested for a deep crease (slower)
        at = np.flatnonzero(edge)  # positions in the middle slice
        if not at.size:
            continue
        rows, cols = np.divmod(at, edge.shape[1])
        if axis == 0:
            centre = (rows + s) * width + cols
        else:
            centre = rows * width + cols + s
        offset = (0, s) if axis == 0 else (s, 0)  # (du, dv) of the pixels either side
        behind = _behind_chord(flat_z, centre, width, offset, (r0, c0), k)
        colour_edge = colour.ravel()[at]
        stepped = np.abs(flat_z[centre + (offset[1] * width + offset[0])] - flat_z[centre - (offset[1] * width
                                                                                          + offset[0])])
        cue = (behind > p["concavity"]) | (stepped > p["step"])
        if p["jump"] < 1.0:  # (only a colour edge reads the cue: the depth step is measured there alone)
            ask = np.flatnonzero(colour_edge & ~cue)
            cue[ask] = _neighbour_jump(flat_z, centre[ask], width, offset, (r0, c0), k) > p["jump"]
        hit = centre[(cue & colour_edge) | (behind > p["crease"])]
        out.ravel()[hit] = True
    return out


def _behind_chord(flat_z: np.ndarray, centre: np.ndarray, width: int, offset: tuple[int, int],
                  origin: tuple[int, int], k: np.ndarray) -> np.ndarray:
    """How far (m) each pixel `centre` (flat, in a region `width` wide whose corner is image pixel `origin`
    (row, column)) lies behind the chord between the pixels `offset` (du, dv) before and after it, along its
    viewing ray: camera-frame points z·(a, b, 1), a = (u − cx)/fx, b = (v − cy)/fy (float32)."""
    du, dv = offset
    step = dv * width + du
    v, u = np.divmod(centre, width)
    a = ((u + origin[1] - k[0, 2]) / k[0, 0]).astype(np.float32)
    b = ((v + origin[0] - k[1, 2]) / k[1, 1]).astype(np.float32)
    da, db = np.float32(du / k[0, 0]), np.float32(dv / k[1, 1])
    z0, z1, z2 = flat_z[centre], flat_z[centre - step], flat_z[centre + step]
    zm = np.float32(0.5) * (z1 + z2)
    dx = z0 * a - (zm * a + np.float32(0.5) * (z2 - z1) * da)  # mid − chord, x
    dy = z0 * b - (zm * b + np.float32(0.5) * (z2 - z1) * db)
    dz = z0 - zm
    return (dx * a + dy * b + dz) / np.sqrt(a * a + b * b + np.float32(1.0))  # > 0: behind the chord


def _neighbour_jump(flat_z: np.ndarray, centre: np.ndarray, width: int, offset: tuple[int, int],
                    origin: tuple[int, int], k: np.ndarray) -> np.ndarray:
    """How much (m) the 3-D gap from each pixel `centre` to an adjacent pixel along `offset`'s axis exceeds the
    gaps next to it (`_behind_chord`'s layout): a depth discontinuity stands out against the spacing on either
    side, a slope (a face seen at a grazing angle) spaces all its pixels alike. The larger of the two sides."""
    du, dv = (1, 0) if offset[0] else (0, 1)
    step = dv * width + du
    v, u = np.divmod(centre, width)
    a = ((u + origin[1] - k[0, 2]) / k[0, 0]).astype(np.float32)
    b = ((v + origin[0] - k[1, 2]) / k[1, 1]).astype(np.float32)
    da, db = np.float32(du / k[0, 0]), np.float32(dv / k[1, 1])

    def gap(i: int, j: int) -> np.ndarray:  # 3-D distance between the pixels i and j steps from the centre
        zi, zj = flat_z[centre + i * step], flat_z[centre + j * step]
        dx = zj * (a + j * da) - zi * (a + i * da)
        dy = zj * (b + j * db) - zi * (b + i * db)
        return np.sqrt(dx * dx + dy * dy + (zj - zi) ** 2)

    g = {i: gap(i, i + 1) for i in (-2, -1, 0, 1)}  # g[i]: pixels i and i + 1
    before = g[0] - np.maximum(g[-1], g[1])  # the gap to the next pixel against its neighbours
    after = g[-1] - np.maximum(g[-2], g[0])  # the gap to the previous pixel against its neighbours
    return np.maximum(before, after)


def separate(labels: np.ndarray, pixels: np.ndarray, shape: tuple[int, int], depth: np.ndarray, rgb: np.ndarray,
             camera, params: dict[str, float] | None = None) -> np.ndarray:
    """`labels` (one per pixel of `pixels`, sorted flat indices; −1 = none) with touching objects separated; new
    labels are numbered after the existing ones. Unchanged (the same array) when nothing separates."""
    import cv2

    p = {**SEPARATION_PARAMS, **(params or {})}
    if not len(pixels) or labels.max() < 0:
        return labels
    h, w = shape
    rows, cols = np.divmod(pixels, w)
    r0, r1, c0, c1 = int(rows.min()), int(rows.max()) + 1, int(cols.min()), int(cols.max()) + 1
    lab = np.full((r1 - r0, c1 - c0), -1, dtype=np.int32)
    lab[rows - r0, cols - c0] = labels
    border = boundary_pixels(depth, rgb, camera, (r0, r1, c0, c1), lab >= 0, p)
    if not border.any():
        return labels
    if p["seal"]:
        grown = cv2.dilate(border.view(np.uint8), cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3)),
                           iterations=int(p["seal"]))
        border = grown.view(bool) & (lab >= 0)
    # pieces never cross components: pixels next to another component's are set aside with the boundary
    inner = (lab >= 0) & ~border
    other = np.zeros(lab.shape, dtype=bool)
    diff = (lab[:, 1:] != lab[:, :-1]) & (lab[:, 1:] >= 0) & (lab[:, :-1] >= 0)
    other[:, 1:] |= diff
    other[:, :-1] |= diff
    diff = (lab[1:] != lab[:-1]) & (lab[1:] >= 0) & (lab[:-1] >= 0)
    other[1:] |= diff
    other[:-1] |= diff
    inner &= ~other
    n_cc, cc, stats, _ = cv2.connectedComponentsWithStats(inner.view(np.uint8), connectivity=4, ltype=cv2.CV_32S)
    sizes = stats[:, cv2.CC_STAT_AREA].astype(np.int64)
    comp_of = np.full(n_cc, -1, dtype=np.int64)
    comp_of[cc[inner]] = lab[inner]
    big = (sizes >= p["min_piece"]) & (comp_of >= 0)
    n_comp = int(labels.max()) + 1
    n_big = np.bincount(comp_of[big], minlength=n_comp)
    if not (n_big > 1).any():
        return labels  # nothing separated: every pixel keeps its label
    # a component's biggest piece keeps its label, its other big pieces get new ones, small pieces and the
    # set-aside pixels go to a neighbouring piece of the same component
    new_label = np.where(comp_of >= 0, comp_of, -1)
    order = np.lexsort((-sizes, comp_of))
    seen = np.zeros(n_comp, dtype=bool)
    next_label = n_comp
    for i in order:
        comp = int(comp_of[i])
        if comp < 0:
            continue
        if seen[comp] and big[i] and n_big[comp] > 1:
            new_label[i] = next_label
            next_label += 1
        seen[comp] = True
    out = lab.copy()
    out[inner] = new_label[cc[inner]]
    colour = np.asarray(rgb, dtype=np.float32)[r0:r1, c0:c1].reshape(-1, 3)
    _attach_same(out, lab, np.flatnonzero((lab >= 0) & ~inner), colour, int(p["attach_passes"]))
    return out[rows - r0, cols - c0].astype(labels.dtype)


def _attach_same(out: np.ndarray, lab: np.ndarray, todo: np.ndarray, colour: np.ndarray, passes: int) -> None:
    """In place: each of the pixels `todo` (flat indices into the 2-D `out`) takes the new label of the 4-neighbour
    nearest in colour (`colour`, flat RGB) among those that have one and the same old label (`lab`), a few
    synchronous passes; pixels no pass reaches keep their old label (already in `out`). Sparse: the work grows
    with the set-aside pixels."""
    hgt, wid = out.shape
    flat_out, flat_lab = out.ravel(), lab.ravel()
    done = np.ones(out.size, dtype=bool)
    done[todo] = False
    r, c = np.divmod(todo, wid)
    neighbour = np.stack([todo + 1, todo - 1, todo + wid, todo - wid], 1)
    inside = np.stack([c < wid - 1, c > 0, r < hgt - 1, r > 0], 1)
    neighbour = np.where(inside, neighbour, todo[:, None])
    same = inside & (flat_lab[neighbour] == flat_lab[todo][:, None])
    for _ in range(passes):
        if not todo.size:
            break
        take = same & done[neighbour]
        hit = take.any(axis=1)
        if not hit.any():
            break
        at, nb, tk = todo[hit], neighbour[hit], take[hit]
        dist = np.sum((colour[nb] - colour[at][:, None, :]) ** 2, axis=2)
        best = np.argmin(np.where(tk, dist, np.inf), axis=1)
        flat_out[at] = flat_out[nb[np.arange(len(best)), best]]
        done[at] = True
        keep = ~hit
        todo, neighbour, same = todo[keep], neighbour[keep], same[keep]
