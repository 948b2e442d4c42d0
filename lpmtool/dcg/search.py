"""Bottom-up beam inference over a phrase tree (eq. 4 / 8).

At each phrase (children first) the engine takes the k best combinations of its children's solutions (the
product of the child beams, truncated to the beam width by summed score), scores every candidate of the
phrase's symbol space in one vectorised call per combination, and derives the phrase's k best assignments of
the correspondence variables. Given the children the variables are independent, so the best assignment
expresses each candidate whose log-odds are positive, and the next best ones flip the least confident decisions
(flipping candidate j costs |log-odds_j|): enumerating the subsets of the k least confident candidates yields the
exact k best. The k best over all combinations form the phrase's beam; the root's best solution is the answer.
"""

from __future__ import annotations

import functools
import heapq
import itertools
import operator
from typing import NamedTuple

import numpy as np


class Solution(NamedTuple):
    """One assignment at a phrase: total log-probability (own factor + children), the expressed candidate
    indices (sorted) and the chosen solution index of each child. (Immutable; a named tuple rather than a frozen
    dataclass: the beam builds a few per phrase, and a frozen dataclass's constructor costs a microsecond.)"""

    score: float
    expressed: tuple[int, ...]
    children: tuple[int, ...]
    children_expressed: tuple[tuple[int, ...], ...] = ()


def child_combinations(beams: list[list[Solution]], width: int) -> list[tuple[float, tuple[int, ...]]]:
    """The `width` best combinations of one solution per child, by summed score (ties: lexicographic)."""
    if not beams:
        return [(0.0, ())]
    # the product in lexicographic order of choices, each summed as `sum` adds its scores (from 0, in child
    # order); a stable sort by score alone, best first, keeps that order among equal sums
    scores = itertools.product(*[[s.score for s in b] for b in beams])
    combos = list(zip(map(sum, scores), itertools.product(*[range(len(b)) for b in beams]), strict=True))
    combos.sort(key=_first, reverse=True)
    return combos[:width]


_first = operator.itemgetter(0)


def k_best_assignments(log_odds: np.ndarray, k: int) -> list[tuple[float, tuple[int, ...]]]:
    """The k most probable assignments of independent binary variables with these log-odds.

    Returns (log-probability, expressed indices) best first. Exact: the k best flip subsets of the
    min(k, 8) least confident decisions (ties: fewer flips, then lexicographic), enumerated in plain Python
    over a handful of floats.
    """
    log_odds = np.asarray(log_odds, dtype=float)
    on = log_odds > 0
    # log P(assignment) = sum of log sigmoid(±z); the best assignment takes the sign of each z
    base = float(-np.logaddexp(0.0, -np.abs(log_odds)).sum())
    cost = np.abs(log_odds)
    m = min(k, cost.size, 8)
    weakest = np.argsort(cost, kind="stable")[:m].tolist() if m else []
    wcost = cost[weakest].tolist() if m else []
    options = []
    for r in range(m + 1):
        for pos in itertools.combinations(range(m), r):
            subset = tuple(weakest[i] for i in pos)
            options.append((base - sum(wcost[i] for i in pos) if pos else base, subset))
    best = heapq.nsmallest(k, options, key=lambda o: (-o[0], len(o[1]), o[1]))
    on_set = set(np.flatnonzero(on).tolist())
    return [(score, tuple(sorted(on_set.symmetric_difference(flips)))) for score, flips in best]


def k_best_assignments_batch(log_odds: np.ndarray, k: int) -> list[list[tuple[float, tuple[int, ...]]]]:
    """`k_best_assignments` for every row of a (combinations, candidates) log-odds matrix, with the numpy
    work done once for all rows (the same results, row by row).

    The per-candidate work (|log-odds|, the base log-probability, the m least confident decisions) is three
    array passes over every row; what remains is per row and tiny (2^m ≤ 16 subsets of m ≤ 4 flips at the
    default beam), so it runs on Python floats rather than through a dozen small numpy calls. A subset's score
    accumulates its flip costs in position order, adding 0.0 where it leaves the position out (x + 0.0 == x,
    costs are >= 0), so each is the float `sum(...)` gives. A row's options are ranked by score alone (a
    stable sort: equal scores keep their order); only a row with equal scores among its k + 1 best needs the
    full key of `k_best_assignments` (score, number of flips, flipped indices), built for that row then."""
    if not (isinstance(log_odds, np.ndarray) and log_odds.ndim == 2 and log_odds.dtype == np.float64):
        log_odds = np.atleast_2d(np.asarray(log_odds, dtype=float))
    rows, n = log_odds.shape
    cost = np.abs(log_odds)
    # (the negation of each row's sum = the sum of the negations: rounding is symmetric; negating a Python
    # float is the same as negating it in numpy)
    base = [-b for b in np.add.reduce(np.logaddexp(0.0, -cost), axis=1).tolist()]
    m = min(k, n, 8)
    subsets, _ = _flip_subsets(m)
    if m:
        weakest = _least(cost, m)
        wcost_l = cost[np.arange(rows)[:, None], weakest].tolist()  # = np.take_along_axis, without its overhead
        weakest_l = weakest.tolist()
    else:
        weakest_l = wcost_l = [[] for _ in range(rows)]
    # per row, its positive candidates (ascending): one nonzero for all rows, cut by their counts
    pos_rows, pos_cols = (log_odds > 0).nonzero()
    cols = pos_cols.tolist()
    if rows == 1:
        on_rows = [cols]
    else:
        ends = list(itertools.accumulate(np.bincount(pos_rows, minlength=rows).tolist()))
        on_rows = [cols[a:b] for a, b in zip([0, *ends[:-1]], ends, strict=True)]
    scores_of = _subset_scorer(m)
    options = range(len(subsets))
    top_k = min(k, len(subsets))
    out = []
    for r in range(rows):
        wk = weakest_l[r]
        sc = scores_of(base[r], wcost_l[r])
        order = sorted(options, key=sc.__getitem__, reverse=True)
        top = order[:k + 1]
        if len({sc[s] for s in top}) < len(top):  # equal scores near the top: the full key decides among
            # the options scoring at least the k-th best score (the others rank after them by any key)
            cutoff = sc[order[top_k - 1]]
            order = sorted((s for s in options if sc[s] >= cutoff),
                           key=lambda s: (-sc[s], len(subsets[s]), tuple(wk[i] for i in subsets[s])))
        on_r = on_rows[r]
        on = set(on_r)
        # (the empty flip set, subset 0, is the sign assignment itself: the positives, ascending already)
        out.append([(sc[s], tuple(sorted(on.symmetric_difference([wk[i] for i in subsets[s]]))) if s
                     else tuple(on_r)) for s in order[:k]])
    return out


#: from this many candidates a row's m least confident decisions are found by partitioning (linear) rather than
#: by a stable argsort of the row (n log n): the SG's complete world models, hundreds to thousands of candidates
_PARTITION_FROM = 384
#: The widest beam the commands accept (`--beam`): inference grows faster than the beam (one instruction of
#: scene05, LPM + SG, measured at load 20: beam 4 64 ms, 16 172 ms, 64 1.4 s, 256 17.9 s).
MAX_BEAM_WIDTH = 64


def _least(cost: np.ndarray, m: int) -> np.ndarray:
    """Per row, the indices of its m smallest costs, smallest first, ties by index: what
    ``np.argsort(cost, axis=1, kind="stable")[:, :m]`` gives. On wide rows without sorting them: every entry up to
    the row's m-th smallest value (`np.partition`), ordered by (row, cost) with a stable sort of just those (the
    ties at that value keep their index order and the first ones are taken)."""
    rows, n = cost.shape
    if n < _PARTITION_FROM:
        return cost.argsort(axis=1, kind="stable")[:, :m]
    threshold = np.partition(cost, m - 1, axis=1)[:, m - 1:m]
    rr, cc = (cost <= threshold).nonzero()  # row by row, indices ascending
    cc = cc[np.lexsort((cost[rr, cc], rr))]  # (lexsort is stable)
    if rr.size == rows * m:  # no tie beyond the m-th: each row holds exactly its m
        return cc.reshape(rows, m)
    starts = np.zeros(rows, dtype=np.intp)
    np.cumsum(np.bincount(rr, minlength=rows)[:-1], out=starts[1:])
    return cc[starts[:, None] + np.arange(m)]


@functools.lru_cache(maxsize=16)
def _subset_scorer(m: int):
    """A function (base, flip costs) -> every subset's score of `_flip_subsets(m)`, ``base`` minus the subset's
    flip costs summed in position order from 0.0: what the loop over `_subset_steps` computed (a subset's sum
    is its parent's plus its last cost), the same floats, written out as straight-line code for this m (no
    per-subset loop or list indexing: the per-row work of `k_best_assignments_batch`)."""
    subsets = _flip_subsets(m)[0]
    lines = ["def scores(b, w):", "    a0 = 0.0"]
    if m:
        lines.append("    " + ", ".join(f"w{i}" for i in range(m)) + ", = w")
    for s, (parent, last) in _subset_steps(m):
        lines.append(f"    a{s} = a{parent} + w{last}")
    lines.append("    return [" + ", ".join(f"b - a{s}" for s in range(len(subsets))) + "]")
    namespace: dict = {}
    exec("\n".join(lines), namespace)  # noqa: S102 (generated from the subsets above, no outside input)
    return namespace["scores"]


@functools.lru_cache(maxsize=16)
def _subset_steps(m: int) -> tuple[tuple[int, tuple[int, int]], ...]:
    """Per non-empty subset of `_flip_subsets(m)` (by index): (its index, (its parent's index, its last
    position)), parents before children (the parent is the subset without its last position, one smaller)."""
    subsets = _flip_subsets(m)[0]
    index = {pos: s for s, pos in enumerate(subsets)}
    return tuple((s, (index[pos[:-1]], pos[-1])) for s, pos in enumerate(subsets) if pos)


@functools.lru_cache(maxsize=16)
def _flip_subsets(m: int) -> tuple[list[tuple[int, ...]], np.ndarray]:
    """The subsets of m flip positions (by size, then lexicographic: `itertools.combinations`) and their
    (S, m) membership mask; the same for every call with this m."""
    subsets = [pos for r in range(m + 1) for pos in itertools.combinations(range(m), r)]
    mask = np.zeros((len(subsets), m), dtype=bool)
    for s, pos in enumerate(subsets):
        mask[s, list(pos)] = True
    mask.flags.writeable = False
    return subsets, mask
