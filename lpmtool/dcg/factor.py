"""The log-linear factor Ψ(φ, γ, λ, Φ_c [, Υ]) of eq. 5: one scikit-learn `LogisticRegression` over hashed
phrase × candidate conjunction features, shared by every phrase and candidate (as in h2sl).

Scoring is bilinear and vectorised: with phrase tokens p (P of them) and a candidate token matrix T (n × K), the
score of candidate j is b + Σ_k Σ_p w[mix(p, T[j, k])]. The features are hashed into `N_BUCKETS` columns (no vocabulary to build). The P × U weight table over the U distinct candidate
tokens of the phrase is looked up once, then each candidate's score is a gather-and-sum: the cost grows with the
number of candidates (the symbol space) and not with Python loops; see `_bilinear` for how the distinct tokens
are found without sorting.
"""

from __future__ import annotations

import functools
import itertools
import weakref
from collections import deque

import numpy as np

from lpmtool.dcg.hashing import PAD, conjoin, mix

#: Hashed feature columns. Distinct features number in the tens of thousands, so collisions are rare.
N_BUCKETS = 1 << 20
#: Direct-address slots for the distinct tokens of one scoring call (tens to hundreds of them).
_SLOTS = 1 << 12
_SLOT_MASK = np.uint64(_SLOTS - 1)
_BUCKET_MASK = np.uint64(N_BUCKETS - 1)
#: Factors of a process that hold their dense bucket table at one time (`_bucket_weights`), oldest first.
TABLES_KEPT = 8
_TABLE_HOLDERS: deque[weakref.ref] = deque()
#: `_tables` memoises each token's weight per phrase-token group when a phrase has at most this many distinct
#: tokens (`LogLinearFactor._memo_tables`), for at most `_MEMO_GROUPS` groups at a time
_MEMO_DISTINCT = 32
_MEMO_GROUPS = 4096
#: the second direct-address table's slot bits (`_distinct_tokens`): above the first's
_SECOND_SHIFT = np.uint64(12)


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
        self.__dict__.pop("_weight_memo", None)
        self.__dict__.pop("_sorted_weight_memo", None)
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
        state.pop("_weight_memo", None)
        state.pop("_sorted_weight_memo", None)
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
                      asked_tokens: np.ndarray, lexical: tuple[np.ndarray, np.ndarray] | None = None
                      ) -> tuple[tuple[np.ndarray, np.ndarray], list[np.ndarray]]:
        """Every score of one phrase in one pass: what `lexical_part`, `structural_part` and the engine's
        "asked" column gave, call by call, with the distinct tokens found once for the static tokens and every
        group of combinations.

        `groups`: (structural phrase tokens, the group's candidate token rows stacked (m·n, K) with a PAD
        placeholder for the "asked" column, or the list of the m (n, K) blocks to stack, each member's
        placeholder column). `asked`: the tokens the words ask for (sorted, distinct: `TokenLexicon.expected`);
        `asked_tokens`: the (all, most, missing) column tokens. `lexical`: a memoised
        (lexical part, per-candidate asked count of the static tokens), or None to compute it here.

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
            lexical = self._static_part(lexical_tokens, static, asked)
        # a group's rows may come as a list of (n, K) blocks of one width (its members, not stacked: the
        # flattening below copies them once)
        arrays = [static] if lexical is None else []
        sizes = [static.size] if lexical is None else []
        layouts = []  # per group: None, or its `SplitRows` members' (width, heads) (`_split_parts`)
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
        # (axis=None: every segment flattened, in order, by one call)
        flat = np.concatenate(arrays, axis=None) if len(arrays) > 1 else arrays[0].ravel()
        pos = (flat != PAD).nonzero()[0]  # = np.flatnonzero(flat), 3x faster through the boolean mask
        present = flat[pos]
        idx, distinct = _distinct_tokens(present)
        distinct = np.concatenate([distinct, asked_tokens])
        ptoks = ([lexical_tokens] if lexical is None else []) + [g[0] for g in groups]
        starts = [0, *itertools.accumulate(sizes)]
        cuts = pos.searchsorted(starts).tolist()
        tables = self._tables(ptoks, distinct, idx, cuts[1] if lexical is None else None, asked_tokens.size)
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
            rows = (b - a) // k
            vals = values[a:b].reshape(rows, k)
            if asked.size:
                count = np.bincount((hit_at[hcuts[seg]:hcuts[seg + 1]] - a) // k, minlength=rows)
                count += static_count if rows == n else np.tile(static_count, rows // n)
                # the graded token's weight by the count (`_asked_codes`: the grade of every possible count)
                weight = table[u_asked + _asked_codes(asked.size, k + static.shape[1] + 1)][count]
                if len(widths) == 1:
                    vals[:, widths[0]] = weight
                else:
                    col = np.repeat(np.asarray(widths, dtype=np.intp), n)
                    vals[np.arange(rows), col] = weight
            out.append(_row_sums(vals).reshape(rows // n, n))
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

    def _static_part(self, lexical_tokens: np.ndarray, static: np.ndarray, asked: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
        """(intercept + the lexical part, each row's count of asked tokens) of a static token matrix: what
        `phrase_scores` gives for its static segment, from the matrix's entries found once (`_static_entries`).
        Each token's weight is the same column sum (a table of at least two columns), each row the same sum of
        the same (n, K) layout."""
        n, ks = static.shape
        pos, idx, distinct = _static_entries(static)
        if ks == 0:
            return self.intercept_ + np.zeros(n), np.zeros(n, np.int64)
        table = self._group_weights(lexical_tokens, distinct)
        values = np.zeros(static.size)
        values[pos] = table[idx]
        part = np.add.reduce(values.reshape(n, ks), axis=1)
        if asked.size:
            count = np.bincount(pos[_member_sorted(distinct, asked)[idx]] // ks, minlength=n)
        else:
            count = np.zeros(n, np.int64)
        return self.intercept_ + part, count

    def _tables(self, ptoks: list[np.ndarray], distinct: np.ndarray, idx: np.ndarray, static_end: int | None,
                n_tail: int) -> list[np.ndarray]:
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
            return self._memo_tables(ptoks, distinct)
        return [self._group_weights(p, distinct) for p in ptoks]

    def _group_weights(self, ptoks: np.ndarray, distinct: np.ndarray) -> np.ndarray:
        """Each distinct token's summed weight with the phrase tokens `ptoks` (distinct: at least two), from a
        memo per phrase-token group of the tokens weighed so far (sorted, with their weights: one binary search
        for all), the rest computed (a table of at least two columns: the same column sums as any other such
        table) and merged in. A function of the weights, kept for the process (`_MEMO_GROUPS` groups)."""
        memo = self.__dict__.get("_sorted_weight_memo")
        if memo is None or len(memo) > _MEMO_GROUPS:
            memo = self._sorted_weight_memo = {}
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

    def _memo_tables(self, ptoks: list[np.ndarray], distinct: np.ndarray) -> list[np.ndarray]:
        """`_tables` (the single-table case) for a handful of distinct tokens (the LPM's ~10): each phrase-token
        group's summed weight per token, memoised per group and token for the process (a function of the
        weights; the LPM's phrase tokens and symbols recur). A weight not memoised yet is the column sum of a
        table of at least two columns, the same float as in any other such table."""
        memo = self.__dict__.get("_weight_memo")
        if memo is None or len(memo) > _MEMO_GROUPS:
            memo = self._weight_memo = {}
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
