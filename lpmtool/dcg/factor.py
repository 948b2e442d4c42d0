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

        A weight of 0 drops a row; weights > 1 stand for rows subsampled away (importance weighting).
        """
        self.__dict__.pop("_bucket_table", None)  # the weights change
        hashes, counts, keys, ys, ws = [], [], [], [], []
        for ptoks, ctoks, split, y, w in rows:
            y = np.asarray(y, dtype=bool)
            w = np.ones(len(y)) if w is None else np.asarray(w, dtype=float)
            keep = w > 0
            ctoks, y, w = ctoks[keep], y[keep], w[keep]
            conj = np.concatenate([conjoin(ptoks[0], ctoks[:, :split]), conjoin(ptoks[1], ctoks[:, split:])], axis=1)
            real = conj != PAD
            hashes.append(conj[real])
            counts.append(real.sum(axis=1))
            # An order-independent key per row: identical (features, target) rows merge, their weights add.
            keys.append(np.where(real, mix(conj, 0x51), np.uint64(0)).sum(axis=1, dtype=np.uint64) + y)
            ys.append(y)
            ws.append(w)
        y_all = np.concatenate(ys) if ys else np.zeros(0, dtype=bool)
        if y_all.size == 0 or y_all.all() or not y_all.any():
            raise ValueError("training needs both expressed and unexpressed (phrase, candidate) examples")
        flat, count = np.concatenate(hashes), np.concatenate(counts)
        key, w_all = np.concatenate(keys), np.concatenate(ws)
        del hashes, counts, keys, ys  # the per-group pieces (as much again as the concatenations)
        _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
        weight = np.bincount(inverse.ravel(), weights=w_all)
        starts = np.concatenate([[0], np.cumsum(count)])
        # gather the kept rows' features (vectorised: an index per feature entry)
        lengths = count[first]
        entry = np.repeat(starts[first] - np.concatenate([[0], np.cumsum(lengths)[:-1]]), lengths) + np.arange(
            lengths.sum())
        flat = flat[entry]
        indptr = np.concatenate([[0], np.cumsum(lengths)])
        y_all = y_all[first]
        ws = [weight]
        buckets = (flat & np.uint64(N_BUCKETS - 1)).astype(np.int64)
        # Compress to the buckets training touched (a linear-time remap, no sort): a narrow matrix for the solver
        # and a small model file. Buckets never seen keep weight 0.
        present = np.zeros(N_BUCKETS, dtype=bool)
        present[buckets] = True
        self.vocabulary_ = np.flatnonzero(present)
        cols = (np.cumsum(present) - 1)[buckets]
        # scikit-learn and SciPy are imported here, not at module level: scoring needs only numpy, and a cold
        # `lpmtool ground` should not pay their ~1 s of imports
        import scipy.sparse as sp
        from sklearn.linear_model import LogisticRegression

        X = sp.csr_matrix((np.ones(flat.size, dtype=np.float64), cols, indptr),
                          shape=(y_all.size, self.vocabulary_.size))
        X.sum_duplicates()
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
        lookup into one gather; it is a per-process cache, not saved with the model (`__getstate__`)."""
        table = self.__dict__.get("_bucket_table")
        if table is None:
            table = np.zeros(N_BUCKETS)
            table[self.vocabulary_] = self.coef_
            self._bucket_table = table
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
                      asked_tokens: np.ndarray, lexical: tuple[np.ndarray, np.ndarray] | None = None
                      ) -> tuple[tuple[np.ndarray, np.ndarray], list[np.ndarray]]:
        """Every score of one phrase in one pass: what `lexical_part`, `structural_part` and the engine's
        "asked" column gave, call by call, with the distinct tokens found once for the static tokens and every
        group of combinations.

        `groups`: (structural phrase tokens, the group's candidate token rows stacked (m·n, K) with a PAD
        placeholder for the "asked" column, each member's placeholder column). `asked`: the tokens the words
        ask for; `asked_tokens`: the (all, most, missing) column tokens. `lexical`: a memoised
        (lexical part, per-candidate asked count of the static tokens), or None to compute it here.

        The asked column of a row takes its token from the count of asked tokens among the row's tokens and
        the static ones (graded as `model._asked_column`), and its weight from the same table as the row's
        other tokens. Every token's weight is the column sum of its conjunctions with the phrase tokens, and
        every row sums the same (n, K) layout as before, so the scores are those of the separate calls.
        Returns ((lexical part, static asked count), [(m, n) structural parts per group]).
        """
        n = static.shape[0]
        segments = ([static] if lexical is None else []) + [g[1] for g in groups]
        flat = np.concatenate([a.ravel() for a in segments]) if len(segments) > 1 else segments[0].ravel()
        pos = (flat != PAD).nonzero()[0]  # = np.flatnonzero(flat), 3x faster through the boolean mask
        present = flat[pos]
        idx, distinct = _distinct_tokens(present)
        distinct = np.concatenate([distinct, asked_tokens])
        ptoks = ([lexical_tokens] if lexical is None else []) + [g[0] for g in groups]
        table_all = self.weights(mix(np.concatenate(ptoks)[:, None], distinct[None, :]))
        tables, at = [], 0
        for p in ptoks:
            tables.append(table_all[at:at + p.size].sum(axis=0))
            at += p.size
        starts = [0, *itertools.accumulate(a.size for a in segments)]
        cuts = np.searchsorted(pos, starts).tolist()
        values = np.zeros(flat.size)
        for t, a, b in zip(tables, cuts[:-1], cuts[1:], strict=True):
            values[pos[a:b]] = t[idx[a:b]]
        hits = None
        if asked.size:
            hits = np.zeros(flat.size, dtype=bool)
            hits[pos] = _member(distinct, asked)[idx]
        seg = 0
        if lexical is None:
            ks = static.shape[1]
            part = values[:n * ks].reshape(n, ks).sum(axis=1) if ks else np.zeros(n)
            count = hits[:n * ks].reshape(n, ks).sum(axis=1) if hits is not None and ks else np.zeros(n, np.int64)
            lexical = (self.intercept_ + part, count)
            seg = 1
        lexical_part, static_count = lexical
        out = []
        for (_, stacked, widths), table in zip(groups, tables[seg:], strict=True):
            a, b = starts[seg], starts[seg + 1]
            rows, k = stacked.shape
            vals = values[a:b].reshape(rows, k)
            if asked.size:
                count = np.count_nonzero(hits[a:b].reshape(rows, k), axis=1) + np.tile(static_count, rows // n)
                share = count / asked.size
                code = np.where(share >= 1.0, 0, np.where(share >= 0.5, 1, 2))
                weight = table[distinct.size - asked_tokens.size + code]
                col = np.repeat(np.asarray(widths, dtype=np.intp), n)
                vals[np.arange(rows), col] = weight
            out.append(vals.sum(axis=1).reshape(rows // n, n))
            seg += 1
        return (lexical_part, static_count), out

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


def _member(values: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """``np.isin(values, wanted)`` for a handful of wanted tokens (equality tests, no sort)."""
    hit = np.zeros(values.shape, dtype=bool)
    for t in wanted.tolist():
        hit |= values == np.uint64(t)
    return hit
