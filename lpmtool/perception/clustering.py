"""Clustering the pixels above the table into connected components (step 4 of
`lpmtool.perception.segmentation`): 4-neighbours linked when their 3-D points are close, set-aside boundary
pixels re-attached sparsely, components grouped by runs, and on noisy frames the table-coloured rims dropped."""

from __future__ import annotations

import numpy as np

from lpmtool.perception.cloud import camera_constants

#: `_components` computes its links in blocks of about this many pixels, whole rows (the scratch stays in the
#: cache).
_LINK_BLOCK = 1 << 15


def _components(depth: np.ndarray, camera, pixels: np.ndarray, link: float,
                mask: np.ndarray | None = None) -> np.ndarray:
    """Connected-component label of each of `pixels` (sorted flat indices; −1 = none): 4-neighbours are linked
    when their 3-D points are within `link`.

    The link test is exact and works on the depth image itself, with no point grid: with z-depth ``z`` and the
    normalised image coordinates ``a = (u − cx)/fx``, ``b = (v − cy)/fy``, a pixel's camera point is
    ``z·(a, b, 1)``, so between right neighbours ``Δx = Δz·a + z₂/fx``, ``Δy = Δz·b``, ``Δz`` (and symmetrically
    for down neighbours); the distance is the same in every frame. Only the bounding box of the pixels is
    touched, in float32, as one flat run of pixels (a right neighbour is the next pixel, a down neighbour the
    pixel a box row on), in blocks of whole rows with the scratch in the cache; ``a``, ``b`` and ``a² + 1``,
    ``b² + 1`` per column and row are kept per camera (`_pixel_terms`) and broadcast over a block. Pixels with a cut link (a depth discontinuity)
    are set aside, the rest is labelled by ``cv2.connectedComponents`` with 4-connectivity (16-bit labels where
    they cannot overflow), and the set-aside pixels then take the label of a linked neighbour (a few passes). A pixel with no linked labelled neighbour stays unlabelled (−1): sensor speckle.
    Label numbers carry no meaning (`segment` orders candidates by their first pixel).
    """
    import cv2

    h, w = depth.shape
    r0 = int(pixels[0]) // w
    r1 = int(pixels[-1]) // w + 1
    rows = r1 - r0
    if mask is None:
        full = np.zeros(rows * w, dtype=bool)
        full[pixels - r0 * w] = True
        full = full.reshape(rows, w)
    else:
        full = mask.reshape(h, w)[r0:r1]
    used = np.flatnonzero(full.any(axis=0))
    c0, c1 = int(used[0]), int(used[-1]) + 1
    cols = c1 - c0
    n = rows * cols
    # the bounding box of the pixels, as one flat C-ordered run: a right neighbour is the next pixel (not across
    # a row end), a down neighbour the pixel `cols` on
    valid = np.ascontiguousarray(full[:, c0:c1]).reshape(-1)
    right, down = _links(depth, camera, (r0, r1, c0, c1), link)
    right, down = right[:n - 1], down[:n - cols]
    both_r = valid[1:] & valid[:-1]
    both_r[cols - 1::cols] = False  # the last pixel of a row has no right neighbour
    both_d = valid[cols:] & valid[:-cols]
    right &= both_r
    down &= both_d
    broken = np.zeros(n, dtype=bool)
    cut = both_r > right
    broken[1:] = cut
    broken[:-1] |= cut
    cut = both_d > down
    broken[cols:] |= cut
    broken[:-cols] |= cut
    # 16-bit labels when they cannot overflow: a 4-connected image of N pixels has at most ⌈N/2⌉ components
    kind = cv2.CV_16U if n < 2 * np.iinfo(np.uint16).max else cv2.CV_32S
    _, lab = cv2.connectedComponents((valid > broken).view(np.uint8).reshape(rows, cols), connectivity=4,
                                     ltype=kind)
    lab = lab.reshape(-1)
    link_r = np.zeros(n, dtype=bool)
    link_r[:-1] = right
    link_d = np.zeros(n, dtype=bool)
    link_d[:-cols] = down
    lab = _attach(lab, np.flatnonzero(valid & broken), link_r, link_d, cols)
    out = lab[valid].astype(np.int32)  # the pixels in order: sorted, like the box in raster order
    out -= 1
    return out


def _links(depth: np.ndarray, camera, box: tuple[int, int, int, int], link: float) -> tuple[np.ndarray, np.ndarray]:
    """For each pixel of the box ``(r0, r1, c0, c1)`` as one flat C-ordered run: is its 3-D point within `link` of
    its right neighbour's, and of its down neighbour's (`_components`: the exact test on the depth image, in
    float32, blocks of whole rows; the pairs that leave the box are the caller's to drop)."""
    h, w = depth.shape
    r0, r1, c0, c1 = box
    rows, cols = r1 - r0, c1 - c0
    n = rows * cols
    # the box's depth with one spare row, so that every block of whole rows has its right and down neighbours
    # (the pairs that leave the box are dropped below)
    z = np.zeros(n + cols, dtype=np.float32)
    z[:n].reshape(rows, cols)[:] = np.asarray(depth, dtype=np.float32)[r0:r1, c0:c1]
    a_col, aa1_col, b_row, bb1_row, inv_fx, inv_fy = _pixel_terms(camera, h, w)
    step = max(1, _LINK_BLOCK // cols)  # rows per block
    a, aa1 = np.tile(a_col[c0:c1], min(step, rows)), np.tile(aa1_col[c0:c1], min(step, rows))
    b, bb1 = b_row[r0:r1, None], bb1_row[r0:r1, None]
    limit = np.float32(link * link)
    right = np.empty(n, dtype=bool)
    down = np.empty(n, dtype=bool)
    t1, t2, t3 = (np.empty(min(step, rows) * cols, dtype=np.float32) for _ in range(3))
    with np.errstate(invalid="ignore", over="ignore"):
        for i in range(0, rows, step):
            j = min(i + step, rows)
            s, e, k = i * cols, j * cols, (j - i) * cols
            for gap, out in ((1, right), (cols, down)):
                z2 = z[s + gap:e + gap]
                dz = np.subtract(z2, z[s:e], out=t1[:k])
                if gap == 1:
                    d = np.multiply(dz, a[:k], out=t2[:k])
                    d += np.multiply(z2, inv_fx, out=t3[:k])
                else:
                    d = np.multiply(dz.reshape(j - i, cols), b[i:j], out=t2[:k].reshape(j - i, cols)).reshape(-1)
                    d += np.multiply(z2, inv_fy, out=t3[:k])
                d *= d
                dz *= dz
                if gap == 1:
                    dz.reshape(j - i, cols)[:] *= bb1[i:j]
                else:
                    dz *= aa1[:k]
                d += dz
                np.less(d, limit, out=out[s:e])
    return right, down


def _attach(lab: np.ndarray, todo: np.ndarray, link_r: np.ndarray, link_d: np.ndarray, w: int,
            passes: int = 4) -> np.ndarray:
    """Give the set-aside pixels `todo` (flat indices into `lab`, a flat label image of width `w`, 0 = none) the
    label of a linked labelled neighbour, trying right, left, down, up in that order; a few synchronous passes,
    so a pixel two steps from a labelled one is reached on the second. Sparse: the work grows with the set-aside
    pixels (object boundaries), not with the image, and the four neighbours and links of each are looked up
    once, then read as one (pixels × 4) table per pass. `link_r[i]` links flat pixel i to i + 1 (False on the
    last column), `link_d[i]` links i to i + w (False on the last row).
    """
    size = lab.size
    todo = todo[lab[todo] == 0]
    if not todo.size:
        return lab
    neighbour = todo[:, None] + np.array([1, -1, w, -w])  # right, left, down, up
    linked = np.stack([link_r[todo], link_r[todo - 1] & (todo % w > 0), link_d[todo],
                       link_d[todo - w] & (todo >= w)], axis=1)
    np.clip(neighbour, 0, size - 1, out=neighbour)
    for _ in range(passes):
        value = lab[neighbour]
        take = linked & (value > 0)
        hit = take.any(axis=1)
        if not hit.any():
            break  # nothing changes any more
        rows = np.flatnonzero(hit)
        lab[todo[rows]] = value[rows, np.argmax(take[rows], axis=1)]  # the first linked labelled neighbour
        still = ~hit
        todo, neighbour, linked = todo[still], neighbour[still], linked[still]
        if not todo.size:
            break
    return lab


def _pixel_terms(camera, h: int, w: int) -> tuple:
    """float32 ``a = (u − cx)/fx`` and ``a² + 1`` per column, ``b = (v − cy)/fy`` and ``b² + 1`` per row (the values
    `_components` computes), ``1/fx``, ``1/fy``: kept per camera."""
    def make(centre: np.ndarray, rays: np.ndarray) -> tuple:
        k = np.asarray(camera.intrinsics, dtype=np.float64)
        fx, fy, cx, cy = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
        a = ((np.arange(w) - cx) / fx).astype(np.float32)
        b = ((np.arange(h) - cy) / fy).astype(np.float32)
        return a, a * a + 1, b, b * b + 1, np.float32(1.0 / fx), np.float32(1.0 / fy)
    return camera_constants(camera, "pixel_terms", make)


def _group(labels: np.ndarray, min_pixels: float) -> tuple[np.ndarray, np.ndarray]:
    """The components of at least `min_pixels` pixels: ``(spans, order)`` with ``order`` the positions (into
    `labels`) of their pixels, component after component by label, each in raster order (what a stable sort of
    the labels gives), and ``spans`` (K × 2) each component's [start, end) in ``order``.

    A component's pixels, in raster order, are its runs of equal consecutive labels in order: the runs (a few per
    row and object, not per pixel) are sorted stably by label and expanded, so no per-pixel sort.
    """
    n = len(labels)
    run_start = np.flatnonzero(labels[1:] != labels[:-1])
    run_start += 1
    run_start = np.concatenate((np.zeros(1, dtype=run_start.dtype), run_start))
    run_label = labels[run_start]
    run_len = np.diff(run_start, append=n)
    labelled = run_label >= 0
    if not labelled.any():
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int64)
    sizes = np.bincount(run_label[labelled], weights=run_len[labelled]).astype(np.int64)
    big = sizes >= min_pixels
    keep = labelled & big[np.where(labelled, run_label, 0)]
    run_start, run_label, run_len = run_start[keep], run_label[keep], run_len[keep]
    rank = np.argsort(run_label, kind="stable")
    run_start, run_len = run_start[rank], run_len[rank]
    placed = np.cumsum(run_len)
    order = np.repeat(run_start - (placed - run_len), run_len) + np.arange(int(placed[-1]) if len(placed) else 0)
    ends = np.cumsum(sizes[big])
    return np.stack([ends - sizes[big], ends], axis=1), order


def _drop_table_coloured_rim(labels: np.ndarray, idx: np.ndarray, shape: tuple[int, int], rgb: np.ndarray,
                             table_rgb: np.ndarray) -> np.ndarray:
    """`labels` without the rim pixels (a 4-neighbour outside the component) whose colour is nearer the table's
    than the mean colour of their component's inner pixels: background that took an object's depth."""
    h, w = shape
    r0, r1 = int(idx[0]) // w, int(idx[-1]) // w + 1
    image = np.full((r1 - r0) * w, -1, dtype=np.int32)
    local = idx - r0 * w
    image[local] = labels
    image = image.reshape(r1 - r0, w)
    edge = np.zeros(image.shape, dtype=bool)
    edge[:, 1:] |= image[:, 1:] != image[:, :-1]
    edge[:, :-1] |= image[:, 1:] != image[:, :-1]
    edge[1:] |= image[1:] != image[:-1]
    edge[:-1] |= image[1:] != image[:-1]
    rim = edge.ravel()[local] & (labels >= 0)
    colour = np.asarray(rgb, dtype=np.float32).reshape(-1, 3)[idx]
    inner = ~rim & (labels >= 0)
    n = int(labels.max()) + 1 if len(labels) and labels.max() >= 0 else 0
    count = np.bincount(labels[inner], minlength=n).astype(np.float32)
    mean = np.stack([np.bincount(labels[inner], weights=colour[inner, c], minlength=n) for c in range(3)], 1)
    mean /= np.maximum(count, 1)[:, None]
    at = np.flatnonzero(rim)
    own = mean[labels[at]]
    d_own = np.sum((colour[at] - own) ** 2, axis=1)
    d_table = np.sum((colour[at] - np.asarray(table_rgb, dtype=np.float32)) ** 2, axis=1)
    out = labels.copy()
    out[at[(d_table < d_own) & (count[labels[at]] > 0)]] = -1
    return out
