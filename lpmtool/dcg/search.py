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

import heapq
import itertools
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Solution:
    """One assignment at a phrase: total log-probability (own factor + children), the expressed candidate
    indices (sorted) and the chosen solution index of each child."""

    score: float
    expressed: tuple[int, ...]
    children: tuple[int, ...]
    children_expressed: tuple[tuple[int, ...], ...] = ()


def child_combinations(beams: list[list[Solution]], width: int) -> list[tuple[float, tuple[int, ...]]]:
    """The `width` best combinations of one solution per child, by summed score (ties: lexicographic)."""
    if not beams:
        return [(0.0, ())]
    ranges = [range(len(b)) for b in beams]
    combos = [(sum(b[i].score for b, i in zip(beams, choice, strict=True)), choice) for choice in itertools.product(*ranges)]
    combos.sort(key=lambda c: (-c[0], c[1]))
    return combos[:width]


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
    work done once for all rows (the same results, row by row)."""
    log_odds = np.atleast_2d(np.asarray(log_odds, dtype=float))
    rows, n = log_odds.shape
    cost = np.abs(log_odds)
    base = (-np.logaddexp(0.0, -cost)).sum(axis=1).tolist()
    m = min(k, n, 8)
    weakest = np.argsort(cost, axis=1, kind="stable")[:, :m] if m else np.zeros((rows, 0), dtype=np.int64)
    wcost = np.take_along_axis(cost, weakest, axis=1).tolist()
    weakest_l = weakest.tolist()
    subsets = [pos for r in range(m + 1) for pos in itertools.combinations(range(m), r)]
    on_rows = [set(np.flatnonzero(row).tolist()) for row in log_odds > 0]
    out = []
    for r in range(rows):
        wk, wc, b = weakest_l[r], wcost[r], base[r]
        options = [(b - sum(wc[i] for i in pos) if pos else b, tuple(wk[i] for i in pos)) for pos in subsets]
        # = heapq.nsmallest(k, ...) (documented equivalent), faster for the 2^m <= 256 options
        best = sorted(options, key=lambda o: (-o[0], len(o[1]), o[1]))[:k]
        out.append([(score, tuple(sorted(on_rows[r].symmetric_difference(flips)))) for score, flips in best])
    return out
