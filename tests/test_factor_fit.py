"""`LogLinearFactor.fit` builds its training matrix group by group (bucket numbers of first-seen rows only, the
input released as it goes): the weights must be those of hashing every row, concatenating and deduplicating
all at once, which is what the factor did before (and is written out here as the reference)."""

from __future__ import annotations

import numpy as np
import pytest

from lpmtool.dcg.factor import N_BUCKETS, LogLinearFactor
from lpmtool.dcg.hashing import PAD, conjoin, mix


def _reference_fit(rows, **kw) -> LogLinearFactor:
    """The all-at-once construction: every row's conjunction hashes, one `np.unique` over the row keys."""
    import scipy.sparse as sp
    from sklearn.linear_model import LogisticRegression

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
        keys.append(np.where(real, mix(conj, 0x51), np.uint64(0)).sum(axis=1, dtype=np.uint64) + y)
        ys.append(y)
        ws.append(w)
    flat, count, key = np.concatenate(hashes), np.concatenate(counts), np.concatenate(keys)
    y_all, w_all = np.concatenate(ys), np.concatenate(ws)
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    weight = np.bincount(inverse.ravel(), weights=w_all)
    starts = np.concatenate([[0], np.cumsum(count)])
    feats = [flat[starts[i]:starts[i] + count[i]] for i in first]
    indptr = np.concatenate([[0], np.cumsum([f.size for f in feats])])
    buckets = (np.concatenate(feats) & np.uint64(N_BUCKETS - 1)).astype(np.int64)
    vocabulary = np.unique(buckets)
    X = sp.csr_matrix((np.ones(buckets.size), np.searchsorted(vocabulary, buckets), indptr),
                      shape=(first.size, vocabulary.size))
    X.sum_duplicates()
    clf = LogisticRegression(solver="liblinear", **kw).fit(X, y_all[first], sample_weight=weight)
    f = LogLinearFactor()
    f.coef_, f.intercept_, f.vocabulary_ = clf.coef_.ravel(), float(clf.intercept_[0]), vocabulary
    f.n_distinct_examples_, f.n_examples_ = int(first.size), int(w_all.size)
    return f


def _groups(seed: int, n_groups: int = 60):
    """Random groups with what real training has: PAD entries, rows repeated within and across groups,
    dropped (weight 0) and importance-weighted rows, a few phrase-token sets shared by many groups."""
    rng = np.random.default_rng(seed)
    vocab = rng.integers(1, 2**63, size=40, dtype=np.uint64)
    phrase_sets = [(rng.choice(vocab, 3, replace=False), rng.choice(vocab, 2, replace=False)) for _ in range(4)]
    template = rng.choice(np.concatenate([vocab[:12], np.zeros(6, dtype=np.uint64)]), size=(8, 5))
    rows = []
    for _ in range(n_groups):
        n = int(rng.integers(3, 12))
        ctoks = rng.choice(np.concatenate([vocab, np.zeros(20, dtype=np.uint64)]), size=(n, 5))
        ctoks[: n // 2] = template[rng.integers(0, len(template), size=n // 2)]  # repeats
        y = rng.random(n) < 0.3
        w = None if rng.random() < 0.5 else np.where(rng.random(n) < 0.2, 0.0, rng.choice([1.0, 1.7, 3.25], n))
        rows.append((phrase_sets[int(rng.integers(0, 4))], ctoks, 2, y, w))
    return rows


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fit_gives_the_weights_of_the_all_at_once_construction(seed):
    rows = _groups(seed)
    ref = _reference_fit(list(rows), C=1.0, max_iter=100, tol=1e-4, random_state=0)
    got = LogLinearFactor(C=1.0, max_iter=100, random_state=0).fit(list(rows))
    assert np.array_equal(got.vocabulary_, ref.vocabulary_)
    assert np.array_equal(got.coef_, ref.coef_)
    assert got.intercept_ == ref.intercept_
    assert (got.n_distinct_examples_, got.n_examples_) == (ref.n_distinct_examples_, ref.n_examples_)
    assert got.n_distinct_examples_ < got.n_examples_  # the repeats were merged


def test_fit_releases_its_input_groups():
    rows = _groups(3)
    LogLinearFactor().fit(rows)
    assert rows == [None] * len(rows)


def test_fit_refuses_rows_of_one_class():
    rows = [(g[0], g[1], g[2], np.zeros(len(g[3]), dtype=bool), None) for g in _groups(4)]
    with pytest.raises(ValueError, match="both expressed and unexpressed"):
        LogLinearFactor().fit(rows)


def test_only_a_few_factors_hold_their_dense_scoring_table_at_once():
    """Code holding many fitted factors (exp 2's 100 held-out LPMs) keeps at most `TABLES_KEPT` 8 MB tables;
    a factor whose table was dropped rebuilds the same weights when it scores again."""
    from lpmtool.dcg import factor as F

    factors = []
    for k in range(F.TABLES_KEPT + 4):
        f = F.LogLinearFactor()
        f.vocabulary_, f.coef_ = np.array([3, 7 + k]), np.array([0.5, -1.0 - k])
        factors.append(f)
        f.weights(np.array([3], dtype=np.uint64))
    assert sum("_bucket_table" in f.__dict__ for f in factors) == F.TABLES_KEPT
    first = factors[0]
    assert "_bucket_table" not in first.__dict__
    assert first.weights(np.array([3, 7, 8], dtype=np.uint64)).tolist() == [0.5, -1.0, 0.0]
