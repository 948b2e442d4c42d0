"""The factor's row machinery: hashing constants, distinct-token tables, row sums over split candidate rows
(`SplitRows`) and the accumulation of training rows (`_FitRows`). Split from `lpmtool.dcg.factor` (the
`LogLinearFactor` itself), which imports these.
"""

from __future__ import annotations

import functools
import weakref

import numpy as np

from lpmtool.dcg.hashing import PAD, conjoin, mix

#: Hashed feature columns. Distinct features number in the tens of thousands, so collisions are rare.
N_BUCKETS = 1 << 20
#: Direct-address slots for the distinct tokens of one scoring call (tens to hundreds of them).
_SLOTS = 1 << 12
_SLOT_MASK = np.uint64(_SLOTS - 1)
_BUCKET_MASK = np.uint64(N_BUCKETS - 1)
#: the second direct-address table's slot bits (`_distinct_tokens`): above the first's
_SECOND_SHIFT = np.uint64(12)


def _distinct_tokens(present: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct tokens of `present` (non-PAD) and each entry's position among them, without sorting them
    all: each token claims a slot of a direct-address table by its low bits (one writer per slot wins), the
    tokens that lost their slot claim one of a second table by higher bits, and only those that lose again (two
    collisions, rare) are sorted. A token owns its slot in every entry or in none, so the three groups are
    disjoint. Order: first-table tokens by slot, second-table tokens by slot, then the sorted rest."""
    slot = (present & _SLOT_MASK).astype(np.intp)
    owner = np.zeros(_SLOTS, dtype=np.uint64)  # 0: free (real tokens are never 0)
    owner[slot] = present
    used = (owner != PAD).nonzero()[0]
    slot_index = np.zeros(_SLOTS, dtype=np.intp)
    slot_index[used] = np.arange(used.size)
    idx = slot_index[slot]
    distinct = owner[used]
    collided = (owner[slot] != present).nonzero()[0]
    if collided.size:
        lost = present[collided]
        slot2 = ((lost >> _SECOND_SHIFT) & _SLOT_MASK).astype(np.intp)
        owner2 = np.zeros(_SLOTS, dtype=np.uint64)
        owner2[slot2] = lost
        used2 = (owner2 != PAD).nonzero()[0]
        slot_index[used2] = np.arange(used.size, used.size + used2.size)
        idx[collided] = slot_index[slot2]
        parts = [distinct, owner2[used2]]
        again = (owner2[slot2] != lost).nonzero()[0]
        if again.size:
            rest, inverse = np.unique(lost[again], return_inverse=True)
            idx[collided[again]] = used.size + used2.size + inverse
            parts.append(rest)
        distinct = np.concatenate(parts)
    return idx, distinct


#: id of a read-only static token matrix -> (weak reference to it, its `_static_entries`)
_STATIC_ENTRIES: dict[int, tuple[weakref.ref, tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
_STATIC_ENTRIES_KEPT = 1024


def _static_entries(static: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A read-only token matrix's non-PAD flat positions, each one's index among its distinct tokens, and the
    distinct tokens (at least two: a weight table of one column would be summed pairwise, not row by row; a
    padding token no entry points to). Kept while the matrix lives (a weak reference: the SG's static matrices
    are tables of their spaces, scored at every phrase that shares them)."""
    key = id(static)
    hit = _STATIC_ENTRIES.get(key)
    if hit is not None and hit[0]() is static:
        return hit[1]
    flat = static.ravel()
    pos = (flat != PAD).nonzero()[0]
    idx, distinct = _distinct_tokens(flat[pos])
    if distinct.size < 2:
        distinct = np.concatenate([distinct, np.ones(2 - distinct.size, dtype=np.uint64)])
    entries = (pos, idx, distinct)
    for a in entries:
        a.flags.writeable = False
    if len(_STATIC_ENTRIES) >= _STATIC_ENTRIES_KEPT:
        _STATIC_ENTRIES.clear()

    def forget(ref: weakref.ref, key: int = key) -> None:
        entry = _STATIC_ENTRIES.get(key)
        if entry is not None and entry[0] is ref:
            del _STATIC_ENTRIES[key]

    _STATIC_ENTRIES[key] = (weakref.ref(static, forget), entries)
    return entries


def _row_sums(vals: np.ndarray) -> np.ndarray:
    """``vals.sum(axis=1)`` bit for bit. Below 8 columns numpy adds a row's values one after the other (to
    +0.0): the same as adding the columns in order, a few whole-column additions instead of a reduction with
    its per-row setup (the LPM's rows are 5 wide); from 8 columns numpy's pairwise lanes, so numpy's sum."""
    k = vals.shape[1]
    if k >= 8 or k == 0:
        return np.add.reduce(vals, axis=1)  # (= vals.sum(axis=1), without its Python wrapper)
    if k == 1:
        return vals[:, 0] + 0.0
    acc = vals[:, 0] + vals[:, 1]
    for j in range(2, k):
        acc += vals[:, j]
    acc += 0.0  # (numpy's sum starts from +0.0: a row of -0.0 sums to 0.0)
    return acc


class SplitRows:
    """A candidate token matrix of `width` columns whose rows from `head.shape[0]` on hold tokens in their first
    ``body.shape[1] - 1`` columns and their last one only: `head` holds the first rows, all columns; `body` the
    others, those columns (the last of them is the matrix's last column, the "asked" placeholder). The SG's
    place, pick and constant rows need a few columns and its object rows many: scored as one (n, width)
    matrix (`LogLinearFactor.phrase_scores`, `_virtual_row_sums`), without holding the body's PAD columns."""

    __slots__ = ("head", "body", "shape")

    def __init__(self, head: np.ndarray, body: np.ndarray, width: int) -> None:
        if body.shape[1] > width or head.shape[1] != width:
            raise ValueError("a SplitRows body is at most as wide as its matrix and its head exactly")
        self.head, self.body = head, body
        self.shape = (head.shape[0] + body.shape[0], width)

    def dense(self) -> np.ndarray:
        """The (n, width) matrix it stands for."""
        out = np.zeros(self.shape, dtype=self.head.dtype)
        h, d = self.head.shape[0], self.body.shape[1] - 1
        out[:h] = self.head
        out[h:, :d] = self.body[:, :d]
        out[h:, -1] = self.body[:, -1]
        return out


def _widened(head: np.ndarray, width: int) -> np.ndarray:
    """`head` with PAD columns appended up to `width` (a group's members of different widths are summed over the
    widest, each with its own asked column: what stacking them zero-padded did)."""
    out = np.zeros((head.shape[0], width), dtype=head.dtype)
    out[:, :head.shape[1]] = head
    return out


def _virtual_row_sums(vals: np.ndarray, width: int, q: int) -> np.ndarray:
    """``dense.sum(axis=1)`` bit for bit, where ``dense`` is (r, width) with `vals`' first ``k - 1`` columns
    (k = ``vals.shape[1]``) in its first columns, `vals`' last column at column `q` (>= k - 1), +0.0 elsewhere,
    without building it.

    numpy sums a row of 8 to 128 values with eight lanes (lane j adds the values at j, j + 8, ... up to the last
    multiple of 8), combines them as ((l0 + l1) + (l2 + l3)) + ((l4 + l5) + (l6 + l7)), adds the rest one
    after the other, and adds that to +0.0. Adding +0.0 changes nothing but the sign of a zero, and a zero's sign
    changes no later sum but a zero one, whose sign the final +0.0 sets: so the PAD columns are left out (a block
    of eight lanes is one addition of (r, 8) arrays, the combination three). Other widths: the dense sum."""
    r, k = vals.shape
    d = k - 1
    if width < 8 or width > 128 or q < d or q >= width:
        dense = np.zeros((r, width))
        dense[:, :d] = vals[:, :d]
        dense[:, q] = vals[:, d]
        return _row_sums(dense)
    lane_end = width - width % 8
    lanes = None
    for lo in range(0, min(d, lane_end), 8):  # the data blocks, in order (the PAD ones add +0.0: left out)
        if lo + 8 <= d:
            block = vals[:, lo:lo + 8]
        else:
            block = np.zeros((r, 8))
            block[:, :d - lo] = vals[:, lo:d]
        lanes = block if lanes is None else lanes + block
    if lanes is None:
        lanes = np.zeros((r, 8))
    if q < lane_end:  # the asked column is in a lane, after the data (q >= d)
        lanes = lanes.copy() if lanes.base is not None or lanes is vals else lanes
        lanes[:, q % 8] += vals[:, d]
    pairs = lanes[:, 0::2] + lanes[:, 1::2]
    quads = pairs[:, 0::2] + pairs[:, 1::2]
    res = quads[:, 0] + quads[:, 1]
    for i in range(lane_end, width):  # the rest, one after the other
        if i < d:
            res += vals[:, i]
        elif i == q:
            res += vals[:, d]
    res += 0.0  # (numpy's +0.0 start: the sign of a zero sum)
    return res


def _member_sorted(values: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """``np.isin(values, wanted)`` for sorted distinct `wanted` tokens (`TokenLexicon.expected`'s): a few
    equality tests for a handful, else one binary search per value (four calls whatever their number)."""
    if wanted.size <= 2:
        return _member(values, wanted)
    at = wanted.searchsorted(values)
    np.minimum(at, wanted.size - 1, out=at)
    return wanted[at] == values


@functools.lru_cache(maxsize=256)
def _asked_codes(n_asked: int, length: int) -> np.ndarray:
    """The asked column's grade (0: all, 1: most, 2: missing; `model._asked_column`) of every count of asked
    tokens below `length`: the same comparisons of ``count / n_asked`` with 1 and 0.5, once per shape."""
    share = np.arange(length) / n_asked
    codes = np.where(share >= 1.0, 0, np.where(share >= 0.5, 1, 2))
    codes.flags.writeable = False
    return codes


def _member(values: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """``np.isin(values, wanted)`` for a handful of wanted tokens (equality tests, no sort)."""
    hit = np.zeros(values.shape, dtype=bool)
    for t in wanted.tolist():
        hit |= values == np.uint64(t)
    return hit


def _trim_heap() -> None:
    """Return the heap's free memory to the system (glibc's ``malloc_trim``; nothing elsewhere).

    Training frees thousands of small arrays (the groups' token blocks, their spaces' memos) that stay in the
    process's heap; the solver's copy of the matrix would otherwise come on top of them: in the production SG
    fit, 0.6 GB of resident memory that nothing used any more."""
    import ctypes

    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc
        pass


class _FitRows:
    """`LogLinearFactor.fit`'s training rows, accumulated group by group in little memory.

    Per row: its key (an order-independent hash of its features and target: identical rows share it), target
    and weight. Features are kept only for the first row of each key (the one the deduplication keeps), and
    only as bucket numbers (uint32: the low bits of the hashes, all the solver's columns depend on), not as
    the (n, P·K) uint64 conjunctions of the group."""

    def __init__(self) -> None:
        self.keys: list[np.ndarray] = []
        self.ys: list[np.ndarray] = []
        self.ws: list[np.ndarray] = []
        self.rows: list[np.ndarray] = []  # global numbers of the rows whose features are kept
        self.lengths: list[np.ndarray] = []
        self.buckets: list[np.ndarray] = []
        self.seen: set[int] = set()
        self.n = 0

    def add(self, ptoks: tuple[np.ndarray, np.ndarray], ctoks: np.ndarray, split: int, y: np.ndarray,
            w: np.ndarray | None) -> None:
        y = np.asarray(y, dtype=bool)
        w = np.ones(len(y)) if w is None else np.asarray(w, dtype=float)
        keep = w > 0
        ctoks, y, w = ctoks[keep], y[keep], w[keep]
        conj = np.concatenate([conjoin(ptoks[0], ctoks[:, :split]), conjoin(ptoks[1], ctoks[:, split:])], axis=1)
        real = conj != PAD
        key = np.where(real, mix(conj, 0x51), np.uint64(0)).sum(axis=1, dtype=np.uint64) + y
        # the rows whose key is new: the first of their key in this group, not seen in an earlier group
        uniq, at = np.unique(key, return_index=True)
        seen = self.seen
        new = [i for k, i in zip(uniq.tolist(), at.tolist(), strict=True) if k not in seen]
        seen.update(uniq.tolist())
        new = np.sort(np.asarray(new, dtype=np.int64))
        if new.size:
            sub = real[new]
            self.rows.append(self.n + new)
            self.lengths.append(sub.sum(axis=1))
            self.buckets.append((conj[new][sub] & _BUCKET_MASK).astype(np.uint32))
        self.keys.append(key)
        self.ys.append(y)
        self.ws.append(w)
        self.n += y.size

    def finish(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(targets, keys, weights) of every row, in order."""
        def cat(parts: list[np.ndarray], dtype: type) -> np.ndarray:
            return np.concatenate(parts) if parts else np.zeros(0, dtype=dtype)

        out = cat(self.ys, bool), cat(self.keys, np.uint64), cat(self.ws, float)
        self.ys = self.keys = self.ws = []
        self.seen = set()
        return out

    def assemble(self, first: np.ndarray, chunk: int = 1 << 16) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(column indices, row pointers, vocabulary): the CSR structure of the rows `first` (the first row of
        each distinct key, in key order), columns compressed to the buckets they touch (a linear-time remap,
        no sort: a narrow matrix for the solver, a small model file; buckets never seen keep weight 0)."""
        kept = np.concatenate(self.rows) if self.rows else np.zeros(0, dtype=np.int64)
        lengths = np.concatenate(self.lengths) if self.lengths else np.zeros(0, dtype=np.int64)
        buckets = np.concatenate(self.buckets) if self.buckets else np.zeros(0, dtype=np.uint32)
        self.rows = self.lengths = self.buckets = []
        # `first` are exactly the kept rows (both: each key's first occurrence), in another order
        where = np.searchsorted(kept, first)
        starts = np.concatenate([[0], np.cumsum(lengths)])
        row_len = lengths[where]
        indptr = np.concatenate([[0], np.cumsum(row_len)])
        present = np.zeros(N_BUCKETS, dtype=bool)
        present[buckets] = True
        vocabulary = np.flatnonzero(present)
        remap = (np.cumsum(present) - 1).astype(np.int32)
        del present
        indices = np.empty(int(indptr[-1]), dtype=np.int32)
        for a in range(0, first.size, chunk):  # the gather in chunks: its index arrays are 8 bytes an entry
            b = min(a + chunk, first.size)
            ln = row_len[a:b]
            src = np.repeat(starts[where[a:b]] - (indptr[a:b] - indptr[a]), ln) + np.arange(int(indptr[b] - indptr[a]))
            indices[indptr[a]:indptr[b]] = remap[buckets[src]]
        return indices, indptr, vocabulary
