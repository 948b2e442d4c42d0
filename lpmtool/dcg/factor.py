"""The log-linear factor Ψ(φ, γ, λ, Φ_c [, Υ]) of eq. 5: one scikit-learn `LogisticRegression` over hashed
phrase × candidate conjunction features, shared by every phrase and candidate (as in h2sl).

Scoring is bilinear and vectorised: with phrase tokens p (P of them) and a candidate token matrix T (n × K), the
score of candidate j is b + Σ_k Σ_p w[mix(p, T[j, k])]. The features are hashed into `N_BUCKETS` columns (no vocabulary to build). The P × U weight table over the U distinct candidate
tokens of the phrase is looked up once, then each candidate's score is a gather-and-sum: the cost grows with the
number of candidates (the symbol space) and not with Python loops; see `_bilinear` for how the distinct tokens
are found without sorting.
"""

from __future__ import annotations

import itertools
import weakref
from collections import deque
from typing import Any

import numpy as np

from lpmtool.dcg.hashing import PAD, mix
from lpmtool.dcg.rows import (  # noqa: F401 - N_BUCKETS and SplitRows re-exported
    _BUCKET_MASK,
    _SLOT_MASK,
    _SLOTS,
    N_BUCKETS,
    SplitRows,
    _asked_codes,
    _distinct_tokens,
    _FitRows,
    _member_sorted,
    _row_sums,
    _static_entries,
    _trim_heap,
    _virtual_row_sums,
    _widened,
)

#: Factors of a process that hold their dense bucket table at one time (`_bucket_weights`), oldest first.
TABLES_KEPT = 8
_TABLE_HOLDERS: deque[weakref.ref] = deque()
#: `_tables` memoises each token's weight per phrase-token group when a phrase has at most this many distinct
#: tokens (`LogLinearFactor._memo_tables`), for at most `_MEMO_GROUPS` groups at a time
_MEMO_DISTINCT = 32
_MEMO_GROUPS = 4096


class LogLinearFactor:
    """Binary correspondence factor: P(φ = true | phrase, candidate, children, context).

    Parameters
    ----------
    C : inverse L2 regularisation strength, passed to `LogisticRegression` as is.
    max_iter : solver iteration bound.
    tol : solver tolerance. scikit-learn averages the loss over the examples, so with ~10^5 rows its default
        (1e-4) stops L-BFGS after a few iterations, far from the optimum: the factor underfits.
    random_state : seed passed to the solver.
    """

    def __init__(self, *, C: float = 1.0, max_iter: int = 500, tol: float = 1e-4, random_state: int = 0) -> None:
        self.C = C
        self.tol = tol
        self.max_iter = max_iter
        self.random_state = random_state

    def fit(self, rows: list[tuple[tuple[np.ndarray, np.ndarray], np.ndarray, int, np.ndarray, np.ndarray | None]]
            ) -> LogLinearFactor:
        """Train on groups `((lexical, structural) phrase tokens, candidate tokens (n, K), split, targets (n,) bool,
        weights or None)`; candidate columns before `split` pair with the lexical phrase tokens, the rest with
        the structural ones.

        A weight of 0 drops a row; weights > 1 stand for rows subsampled away (importance weighting). Identical
        (features, target) rows merge into one, their weights added.

        `rows` is consumed: each group is set to None once its features are taken (with a thousand training
        instructions the groups are the largest thing alive while the solver runs). Memory: each group's
        conjunctions are hashed, keyed and reduced to the bucket numbers (uint32) of the rows not seen before
        (`_FitRows`); the matrix is assembled from those, in chunks (`_assemble`). The matrix, its row order and
        the weights are those of hashing every row, concatenating and deduplicating all at once, so the
        solver's result is the same.
        """
        self.__dict__.pop("_bucket_table", None)  # the weights change
        acc = _FitRows()
        for i, group in enumerate(rows):
            acc.add(*group)
            rows[i] = None
        _trim_heap()  # the released groups are small blocks of the heap: hand them back before the big arrays
        y_all, key, w_all = acc.finish()
        if y_all.size == 0 or y_all.all() or not y_all.any():
            raise ValueError("training needs both expressed and unexpressed (phrase, candidate) examples")
        _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
        weight = np.bincount(inverse.ravel(), weights=w_all)
        del inverse, key
        indices, indptr, self.vocabulary_ = acc.assemble(first)
        y_all = y_all[first]
        # scikit-learn and SciPy are imported here, not at module level: scoring needs only numpy, and a cold
        # `lpmtool ground` should not pay their ~1 s of imports
        import scipy.sparse as sp
        from sklearn.linear_model import LogisticRegression

        X = sp.csr_matrix((np.ones(indices.size, dtype=np.float64), indices, indptr),
                          shape=(y_all.size, self.vocabulary_.size))
        del indices, indptr
        X.sum_duplicates()
        _trim_heap()  # liblinear copies X (16 bytes an entry): not on top of the assembly's freed temporaries
        clf = LogisticRegression(C=self.C, solver="liblinear", max_iter=self.max_iter, tol=self.tol,
                                 random_state=self.random_state)
        clf.fit(X, y_all, sample_weight=weight)
        self.coef_ = clf.coef_.ravel().astype(np.float64)
        self.intercept_ = float(clf.intercept_[0])
        self.n_features_ = int(self.vocabulary_.size)
        self.n_examples_ = int(w_all.size)
        self.n_distinct_examples_ = int(y_all.size)
        self.n_positive_ = int(y_all.sum())  # distinct positive rows
        return self

    def weights(self, hashes: np.ndarray) -> np.ndarray:
        """Weights of hashed features (0 for features never seen in training): one gather from the dense
        per-bucket table (`_bucket_weights`), the same values as searching the compressed vocabulary."""
        return self._bucket_weights()[np.asarray(hashes, dtype=np.uint64) & _BUCKET_MASK]

    def _bucket_weights(self) -> np.ndarray:
        """The weight of every hashed bucket (0 where training saw none), built on first use per process.

        The model stores the compressed `vocabulary_` and `coef_` (a small file); scoring looked each feature
        up by binary search in it, a dozen small numpy calls per scoring call. A dense table (8 MB) turns the
        lookup into one gather; it is a per-process cache, not saved with the model (`__getstate__`). At most
        `TABLES_KEPT` factors of a process hold one at a time: building a table drops the oldest other one (it is
        rebuilt if that factor scores again), so code holding many fitted models (exp 2's 100 held-out LPMs)
        does not hold 8 MB for each."""
        table = self.__dict__.get("_bucket_table")
        if table is None:
            table = np.zeros(N_BUCKETS)
            table[self.vocabulary_] = self.coef_
            self._bucket_table = table
            _TABLE_HOLDERS.append(weakref.ref(self))
            while len(_TABLE_HOLDERS) > TABLES_KEPT:
                holder = _TABLE_HOLDERS.popleft()()
                if holder is not None and holder is not self:
                    holder.__dict__.pop("_bucket_table", None)
        return table

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state.pop("_bucket_table", None)
        return state

    def log_odds(self, phrase_tokens: tuple[np.ndarray, np.ndarray], candidate_tokens: np.ndarray,
                 split: int, *, lexical_part: np.ndarray | None = None) -> np.ndarray:
        """Log-odds of correspondence for every candidate (rows of `candidate_tokens`) at once
        (`lexical_part`: the precomputed `lexical_part(phrase_tokens[0], candidate_tokens[:, :split])`)."""
        if lexical_part is None:
            lexical_part = self.lexical_part(phrase_tokens[0], candidate_tokens[:, :split])
        return lexical_part + self._bilinear(phrase_tokens[1], candidate_tokens[:, split:])

    def structural_part(self, phrase_tokens: np.ndarray, candidate_tokens: np.ndarray) -> np.ndarray:
        """The structural phrase tokens × the candidates' match/context tokens (no intercept)."""
        return self._bilinear(phrase_tokens, candidate_tokens)

    def lexical_part(self, phrase_tokens: np.ndarray, candidate_tokens: np.ndarray) -> np.ndarray:
        """Intercept + the lexical phrase tokens × the candidates' static tokens."""
        return self.intercept_ + self._bilinear(phrase_tokens, candidate_tokens)

    def _bilinear(self, phrase_tokens: np.ndarray, candidate_tokens: np.ndarray) -> np.ndarray:
        """Σ_k Σ_p w[mix(p, T[j, k])] per row j, PAD contributing 0.

        Token matrices are mostly PAD (~90% in the SG's places), and a few dozen distinct tokens fill the rest,
        so sorting entries (`np.unique(..., return_inverse=True)` argsorted all of them and dominated inference)
        is wasted work. Only the real entries are kept, and each finds its token's weight through a small
        direct-address table indexed by the token's low bits (`_SLOTS`); entries whose slot another token
        took (rare) are resolved by sorting just them. A token's weight and the order of each row's sum are
        those of the dense formulation, so scores are bit-identical.
        """
        n, k = candidate_tokens.shape
        if k == 0:
            return np.zeros(n)
        flat = candidate_tokens.ravel()
        real = flat != PAD
        present = flat[real]
        if present.size == 0:
            return np.zeros(n)
        slot = (present & _SLOT_MASK).astype(np.intp)
        owner = np.zeros(_SLOTS, dtype=np.uint64)  # 0: free (real tokens are never 0)
        owner[slot] = present  # one writer per slot wins
        used = np.flatnonzero(owner)
        collided = np.flatnonzero(owner[slot] != present)
        extra, inverse = np.zeros(0, dtype=np.uint64), None
        if collided.size:
            extra, inverse = np.unique(present[collided], return_inverse=True)
        # one weight table over every distinct token (and PAD when there is some, as the dense formulation
        # had): the same (P, U) reduction, so the same rounding
        pad = np.zeros(int(present.size < flat.size), dtype=np.uint64)
        distinct = np.concatenate([owner[used], extra, pad])
        table = self._token_weights(phrase_tokens, distinct)
        slot_weight = np.zeros(_SLOTS)
        slot_weight[used] = table[:used.size]
        weight = slot_weight[slot]
        if collided.size:
            weight[collided] = table[used.size:used.size + extra.size][inverse]
        values = np.zeros(flat.size)
        values[real] = weight
        return values.reshape(n, k).sum(axis=1)

    def phrase_scores(self, lexical_tokens: np.ndarray, static: np.ndarray,
                      groups: list[tuple[np.ndarray, np.ndarray, list[int]]], asked: np.ndarray,
                      asked_tokens: np.ndarray, lexical: tuple[np.ndarray, np.ndarray] | None = None,
                      memo: Any = None) -> tuple[tuple[np.ndarray, np.ndarray], list[np.ndarray]]:
        """Every score of one phrase in one pass: what `lexical_part`, `structural_part` and the engine's
        "asked" column gave, call by call, with the distinct tokens found once for the static tokens and every
        group of combinations.

        `groups`: (structural phrase tokens, the group's candidate token rows stacked (m·n, K) with a PAD
        placeholder for the "asked" column, or the list of the m (n, K) blocks to stack, each member's
        placeholder column). `asked`: the tokens the words ask for (sorted, distinct: `TokenLexicon.expected`);
        `asked_tokens`: the (all, most, missing) column tokens. `lexical`: a memoised
        (lexical part, per-candidate asked count of the static tokens), or None to compute it here. `memo`: where
        the tokens' summed weights per phrase-token group are kept between calls (the DCG's `InferenceMemo`:
        ``weights`` and ``sorted_weights``); None keeps them for this call only.

        The asked column of a row takes its token from the count of asked tokens among the row's tokens and
        the static ones (graded as `model._asked_column`), and its weight from the same table as the row's
        other tokens. Every token's weight is the column sum of its conjunctions with the phrase tokens, and
        every row sums the same (n, K) layout as before, so the scores are those of the separate calls.
        Returns ((lexical part, static asked count), [(m, n) structural parts per group]).
        """
        n = static.shape[0]
        if lexical is None and groups and not static.flags.writeable:
            # a read-only static matrix (the SG's, a table of its space) is decomposed once (`_static_entries`):
            # its part is scored on its own, and the groups as with a memoised lexical part
            lexical = self._static_part(lexical_tokens, static, asked, memo)
        arrays, sizes, layouts = _segments(static if lexical is None else None, groups)
        # (axis=None: every segment flattened, in order, by one call)
        flat = np.concatenate(arrays, axis=None) if len(arrays) > 1 else arrays[0].ravel()
        pos = (flat != PAD).nonzero()[0]  # = np.flatnonzero(flat), 3x faster through the boolean mask
        present = flat[pos]
        idx, distinct = _distinct_tokens(present)
        distinct = np.concatenate([distinct, asked_tokens])
        ptoks = ([lexical_tokens] if lexical is None else []) + [g[0] for g in groups]
        starts = [0, *itertools.accumulate(sizes)]
        cuts = pos.searchsorted(starts).tolist()
        tables = self._tables(ptoks, distinct, idx, cuts[1] if lexical is None else None, asked_tokens.size, memo)
        values = np.zeros(flat.size)
        if len(tables) == 1:
            values[pos] = tables[0][idx]
        else:
            for t, a, b in zip(tables, cuts[:-1], cuts[1:], strict=True):
                values[pos[a:b]] = t[idx[a:b]]
        hcuts = None
        if asked.size:  # the flat positions holding an asked token (ascending), cut by segment: a row's count
            # of them is a bincount of their rows (what summing a boolean mask per row gave)
            hit_at = pos[_member_sorted(distinct, asked)[idx]]
            hcuts = hit_at.searchsorted(starts).tolist()
        seg = 0
        if lexical is None:
            ks = static.shape[1]
            part = np.add.reduce(values[:n * ks].reshape(n, ks), axis=1) if ks else np.zeros(n)
            if hcuts is not None and ks:
                count = np.bincount(hit_at[:hcuts[1]] // ks, minlength=n)
            else:
                count = np.zeros(n, np.int64)
            lexical = (self.intercept_ + part, count)
            seg = 1
        lexical_part, static_count = lexical
        out = []
        u_asked = distinct.size - asked_tokens.size
        for (_, stacked, widths), table, layout in zip(groups, tables[seg:], layouts, strict=True):
            a, b = starts[seg], starts[seg + 1]
            if layout is not None:
                out.append(self._split_parts(values, a, layout, stacked, widths, table, u_asked, asked,
                                             hit_at[hcuts[seg]:hcuts[seg + 1]] if asked.size else None,
                                             static_count, static.shape[1]))
                seg += 1
                continue
            k = stacked[0].shape[1] if isinstance(stacked, list) else stacked.shape[1]
            hits = hit_at[hcuts[seg]:hcuts[seg + 1]] - a if asked.size else None
            out.append(_stacked_part(values[a:b].reshape((b - a) // k, k), n, widths, table, u_asked, asked.size,
                                     hits, static_count, static.shape[1]))
            seg += 1
        return (lexical_part, static_count), out

    @staticmethod
    def _split_parts(values: np.ndarray, start: int, layout: tuple[int, list[np.ndarray]], members: list,
                     widths: list[int], table: np.ndarray, u_asked: int, asked: np.ndarray,
                     hits: np.ndarray | None, static_count: np.ndarray, ks: int) -> np.ndarray:
        """`phrase_scores`' (m, n) structural part of a group of `SplitRows` members, from the flat `values`
        of their heads then their bodies (from `start`): each member's asked column written from its rows'
        counts of asked tokens (`hits`: their flat positions) as for stacked rows, its head rows summed by
        numpy over the group's width, its body rows as numpy sums them at that width (`_virtual_row_sums`:
        the columns a body leaves out are PAD). Members of one width and one body width are read as one
        matrix of heads and one of bodies."""
        width, heads = layout
        m, h = len(members), heads[0].shape[0]
        codes = _asked_codes(asked.size, width + ks + 1) if asked.size else None
        head_end = start + sum(x.size for x in heads)
        kb = members[0].body.shape[1]
        if all(b.body.shape[1] == kb for b in members) and len(set(widths)) == 1:
            q = widths[0]
            rb = members[0].body.shape[0]
            hv = values[start:head_end].reshape(m * h, width)
            bv = values[head_end:head_end + m * rb * kb].reshape(m * rb, kb)
            if codes is not None:
                cut = int(hits.searchsorted(head_end))
                weights = table[u_asked + codes]
                count = np.bincount((hits[:cut] - start) // width, minlength=m * h)
                count += np.tile(static_count[:h], m) if m > 1 else static_count[:h]
                hv[:, q] = weights[count]
                count = np.bincount((hits[cut:] - head_end) // kb, minlength=m * rb)
                count += np.tile(static_count[h:], m) if m > 1 else static_count[h:]
                bv[:, -1] = weights[count]
            return np.concatenate([_row_sums(hv).reshape(m, h),
                                   _virtual_row_sums(bv, width, q).reshape(m, rb)], axis=1)
        out = []
        at_head, at_body = start, head_end
        for head, member, q in zip(heads, members, widths, strict=True):
            body = member.body
            hv = values[at_head:at_head + head.size].reshape(h, width)
            bv = values[at_body:at_body + body.size].reshape(body.shape)
            if codes is not None:
                for vals, lo, cols, col, count_0 in ((hv, at_head, width, q, static_count[:h]),
                                                     (bv, at_body, body.shape[1], body.shape[1] - 1,
                                                      static_count[h:])):
                    mine = hits[(hits >= lo) & (hits < lo + vals.size)]
                    count = np.bincount((mine - lo) // cols, minlength=vals.shape[0]) + count_0
                    vals[:, col] = table[u_asked + codes][count]
            out.append(np.concatenate([_row_sums(hv), _virtual_row_sums(bv, width, q)]))
            at_head += head.size
            at_body += body.size
        return np.stack(out)

    def _static_part(self, lexical_tokens: np.ndarray, static: np.ndarray, asked: np.ndarray, memo: Any = None
                     ) -> tuple[np.ndarray, np.ndarray]:
        """(intercept + the lexical part, each row's count of asked tokens) of a static token matrix: what
        `phrase_scores` gives for its static segment, from the matrix's entries found once (`_static_entries`).
        Each token's weight is the same column sum (a table of at least two columns), each row the same sum of
        the same (n, K) layout."""
        n, ks = static.shape
        pos, idx, distinct = _static_entries(static)
        if ks == 0:
            return self.intercept_ + np.zeros(n), np.zeros(n, np.int64)
        table = self._group_weights(lexical_tokens, distinct, {} if memo is None else memo.sorted_weights)
        values = np.zeros(static.size)
        values[pos] = table[idx]
        part = np.add.reduce(values.reshape(n, ks), axis=1)
        if asked.size:
            count = np.bincount(pos[_member_sorted(distinct, asked)[idx]] // ks, minlength=n)
        else:
            count = np.zeros(n, np.int64)
        return self.intercept_ + part, count

    def _tables(self, ptoks: list[np.ndarray], distinct: np.ndarray, idx: np.ndarray, static_end: int | None,
                n_tail: int, memo: Any = None) -> list[np.ndarray]:
        """Per phrase-token group, each distinct token's summed weight with the group's tokens (`phrase_scores`).

        With the static tokens' entries first (`static_end`: their number; the first group is the lexical
        one), the lexical group is weighed against the tokens of the static entries only and the structural
        groups against those of the other entries and the `n_tail` last ones (the asked tokens): no row reads
        the other weights, and each token's weight is the same column sum (of a (P, U) table, U >= 2: numpy
        adds its rows in order whatever U is). A table holds 0 for the tokens it does not weigh."""
        u = distinct.size
        if static_end is not None and len(ptoks) > 1:
            mine = np.zeros(u, dtype=bool)
            mine[idx[:static_end]] = True
            lex_cols = mine.nonzero()[0]
            mine[:] = False
            mine[idx[static_end:]] = True
            mine[u - n_tail:] = True
            struct_cols = mine.nonzero()[0]
            if lex_cols.size >= 2 and struct_cols.size >= 2:  # (one column would be summed pairwise)
                tables = []
                for cols, group in ((lex_cols, ptoks[:1]), (struct_cols, ptoks[1:])):
                    table_all = self.weights(mix(np.concatenate(group)[:, None], distinct[cols][None, :]))
                    at = 0
                    for p in group:
                        t = np.zeros(u)
                        t[cols] = np.add.reduce(table_all[at:at + p.size], axis=0)
                        tables.append(t)
                        at += p.size
                return tables
        if distinct.size <= _MEMO_DISTINCT:
            return self._memo_tables(ptoks, distinct, {} if memo is None else memo.weights)
        sorted_memo = {} if memo is None else memo.sorted_weights
        return [self._group_weights(p, distinct, sorted_memo) for p in ptoks]

    def _group_weights(self, ptoks: np.ndarray, distinct: np.ndarray, memo: dict) -> np.ndarray:
        """Each distinct token's summed weight with the phrase tokens `ptoks` (distinct: at least two), from a
        memo per phrase-token group of the tokens weighed so far (sorted, with their weights: one binary search
        for all), the rest computed (a table of at least two columns: the same column sums as any other such
        table) and merged in. A function of the weights, kept in `memo` (at most `_MEMO_GROUPS` groups)."""
        if len(memo) > _MEMO_GROUPS:
            memo.clear()
        key = ptoks.tobytes()
        known = memo.get(key)
        if known is not None:
            keys, vals = known
            at = keys.searchsorted(distinct)
            np.minimum(at, keys.size - 1, out=at)
            hit = keys[at] == distinct
            if np.logical_and.reduce(hit):
                return vals[at]
            miss = distinct[~hit]
        else:
            miss = distinct
        fresh = miss if miss.size >= 2 else np.concatenate([miss, miss])
        sums = np.add.reduce(self.weights(mix(ptoks[:, None], fresh[None, :])), axis=0)[:miss.size]
        if known is None:
            keys, vals = miss, sums
        else:
            keys, vals = np.concatenate([keys, miss]), np.concatenate([vals, sums])
        order = keys.argsort()
        memo[key] = keys, vals = keys[order], vals[order]
        at = keys.searchsorted(distinct)
        return vals[at]

    def _memo_tables(self, ptoks: list[np.ndarray], distinct: np.ndarray, memo: dict) -> list[np.ndarray]:
        """`_tables` (the single-table case) for a handful of distinct tokens (the LPM's ~10): each phrase-token
        group's summed weight per token, memoised per group and token for the process (a function of the
        weights; the LPM's phrase tokens and symbols recur). A weight not memoised yet is the column sum of a
        table of at least two columns, the same float as in any other such table. Kept in `memo` (at most
        `_MEMO_GROUPS` groups)."""
        if len(memo) > _MEMO_GROUPS:
            memo.clear()
        tokens = distinct.tolist()
        tables = []
        for p in ptoks:
            known = memo.get(key := p.tobytes())
            if known is None:
                known = memo[key] = {}
            missing = [t for t in tokens if t not in known]
            if missing:
                if len(missing) == 1:  # (a one-column table would be summed pairwise)
                    missing.append(missing[0])
                sums = np.add.reduce(self.weights(mix(p[:, None], np.array(missing, dtype=np.uint64)[None, :])), axis=0)
                known.update(zip(missing, sums.tolist(), strict=True))
            tables.append(np.array([known[t] for t in tokens]))
        return tables

    def _token_weights(self, phrase_tokens: np.ndarray, candidate_tokens: np.ndarray) -> np.ndarray:
        """Per distinct candidate token, the summed weight of its conjunctions with every phrase token."""
        return self.weights(mix(phrase_tokens[:, None], candidate_tokens[None, :])).sum(axis=0)


def _segments(static: np.ndarray | None, groups: list[tuple]) -> tuple[list[np.ndarray], list[int], list]:
    """`LogLinearFactor.phrase_scores`' flat layout: the arrays to flatten in order (the static tokens first
    unless None), each segment's size (the static tokens', then each group's), and per group None or its
    `SplitRows` members' (width, heads) (`_split_parts`). A group's rows may come as a list of (n, K) blocks of
    one width (its members, not stacked: the flattening copies them once)."""
    arrays = [static] if static is not None else []
    sizes = [static.size] if static is not None else []
    layouts = []
    for g in groups:
        if isinstance(g[1], list) and isinstance(g[1][0], SplitRows):
            # the members' heads, then their bodies: with one width and one body width (the usual case)
            # the heads are one (m·h, width) matrix and the bodies one (m·r, k), scored at once
            width = max(g[2]) + 1
            heads = [b.head if b.head.shape[1] == width else _widened(b.head, width) for b in g[1]]
            arrays += heads
            arrays += [b.body for b in g[1]]
            sizes.append(sum(h.size + b.body.size for h, b in zip(heads, g[1], strict=True)))
            layouts.append((width, heads))
        elif isinstance(g[1], list):
            arrays += g[1]
            sizes.append(sum(b.size for b in g[1]))
            layouts.append(None)
        else:
            arrays.append(g[1])
            sizes.append(g[1].size)
            layouts.append(None)
    return arrays, sizes, layouts


def _stacked_part(vals: np.ndarray, n: int, widths: list[int], table: np.ndarray, u_asked: int, n_asked: int,
                  hits: np.ndarray | None, static_count: np.ndarray, ks: int) -> np.ndarray:
    """`LogLinearFactor.phrase_scores`' (m, n) structural part of a group of stacked rows, from their token
    weights `vals` (m·n, k): each row's asked column set from its count of asked tokens (`hits`: their flat
    positions from the group's start, and the static tokens' `static_count`), then the rows summed."""
    rows, k = vals.shape
    if n_asked:
        count = np.bincount(hits // k, minlength=rows)
        count += static_count if rows == n else np.tile(static_count, rows // n)
        # the graded token's weight by the count (`_asked_codes`: the grade of every possible count)
        weight = table[u_asked + _asked_codes(n_asked, k + ks + 1)][count]
        if len(widths) == 1:
            vals[:, widths[0]] = weight
        else:
            col = np.repeat(np.asarray(widths, dtype=np.intp), n)
            vals[np.arange(rows), col] = weight
    return _row_sums(vals).reshape(rows // n, n)
