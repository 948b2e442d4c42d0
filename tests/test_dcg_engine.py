"""The generic DCG: k-best assignments, training then inference, beam widths, determinism, model files."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from dcg_fixtures import LPM_TEXTS, lpm_instruction

from lpmtool.dcg import k_best_assignments
from lpmtool.dcg.hashing import conjoin, mix, tokens
from lpmtool.errors import BadInput
from lpmtool.models.lpm import LanguagePerceptionModel


@pytest.fixture(scope="module")
def tiny():
    return [lpm_instruction(t) for t in LPM_TEXTS]


@pytest.fixture(scope="module")
def lpm(tiny):
    return LanguagePerceptionModel().fit(tiny)


def test_k_best_assignments_are_exact():
    rng = np.random.default_rng(3)
    z = rng.normal(0, 2, size=6)
    brute = []
    for bits in itertools.product([0, 1], repeat=6):
        on = np.array(bits, dtype=bool)
        lp = np.where(on, -np.logaddexp(0, -z), -np.logaddexp(0, z)).sum()
        brute.append((lp, tuple(np.flatnonzero(on))))
    brute.sort(key=lambda b: -b[0])
    got = k_best_assignments(z, 4)
    assert [g[1] for g in got] == [b[1] for b in brute[:4]]
    assert np.allclose([g[0] for g in got], [b[0] for b in brute[:4]])


def test_hashing_is_stable_and_conjunctions_vectorised():
    a = tokens(["w=blue", "type=NP"])
    assert a.tolist() == tokens(["w=blue", "type=NP"]).tolist()
    cand = np.array([[a[0], 0], [a[1], a[0]]], dtype=np.uint64)
    conj = conjoin(a, cand)
    assert conj.shape == (2, 4)
    assert conj[1, 1] == mix(a[0], a[0])  # phrase token 0 × candidate token 1 (row-major: P × K)
    assert (conj[0] == 0).sum() == 2  # padding stays padding


def test_training_then_inference_recovers_the_annotations(tiny, lpm):
    for ins in tiny:
        inf = lpm.infer(ins.phrases)
        assert sorted(inf.root) == sorted(ins.perceptual["/"]), ins.text
        assert {a: sorted(v) for a, v in inf.nodes.items()} == {a: sorted(v) for a, v in ins.perceptual.items()}
        assert set(inf.space_size.values()) == {160}  # the full perceptual space
        assert set(inf.per_phrase_s) == set(ins.phrases.addresses())


def test_generalises_to_an_unseen_combination(lpm):
    # "red" and "cube" were seen, never "green ... near the crackers box" in one sentence
    ins = lpm_instruction("put the green cube near the crackers box")
    assert sorted(lpm.predict(ins.phrases)) == sorted(ins.perceptual["/"])


def test_beam_width_one_versus_four(tiny, lpm):
    for ins in tiny:
        narrow = lpm.infer(ins.phrases, beam_width=1)
        wide = lpm.infer(ins.phrases, beam_width=4)
        # the greedy path is always inside the wider beam, so the wider search never scores worse
        assert wide.score >= narrow.score - 1e-9
        assert sorted(narrow.root) == sorted(wide.root)
    with pytest.raises(ValueError):
        LanguagePerceptionModel(beam_width=0).fit(tiny)


def test_training_is_deterministic(tiny, lpm):
    again = LanguagePerceptionModel().fit(tiny)
    assert np.array_equal(again.dcg_.factor_.coef_, lpm.dcg_.factor_.coef_)
    assert np.array_equal(again.dcg_.factor_.vocabulary_, lpm.dcg_.factor_.vocabulary_)


def test_regularisation_is_a_real_parameter(tiny, lpm):
    strong = LanguagePerceptionModel(C=0.01).fit(tiny)
    assert np.abs(strong.dcg_.factor_.coef_).sum() < np.abs(lpm.dcg_.factor_.coef_).sum()


def test_save_load_and_bad_model_files(tmp_path, tiny, lpm):
    path = lpm.save(tmp_path / "lpm.joblib")
    back = LanguagePerceptionModel.load(path)
    for ins in tiny:
        assert back.predict(ins.phrases) == lpm.predict(ins.phrases)
    with pytest.raises(BadInput, match="run `lpmtool train`"):
        LanguagePerceptionModel.load(tmp_path / "missing.joblib")
    bad = tmp_path / "corrupt.joblib"
    bad.write_bytes(b"not a model")
    with pytest.raises(BadInput, match="corrupt.joblib: not a readable model file.*lpmtool train"):
        LanguagePerceptionModel.load(bad)
    from lpmtool.models.sg import SymbolGroundingModel

    with pytest.raises(BadInput, match="holds a lpm model, not a sg model"):
        SymbolGroundingModel.load(path)


def test_batched_k_best_equals_row_by_row():
    from lpmtool.dcg.search import k_best_assignments_batch

    rng = np.random.default_rng(5)
    z = rng.normal(-1, 2, size=(3, 9))
    for k in (1, 4):
        batched = k_best_assignments_batch(z, k)
        for row, got in zip(z, batched, strict=True):
            want = k_best_assignments(row, k)
            assert [g[1] for g in got] == [w[1] for w in want]
            assert np.allclose([g[0] for g in got], [w[0] for w in want])


def test_batched_k_best_breaks_equal_scores_as_row_by_row():
    """Equal log-odds (symmetric candidates) give equal option scores: the batched ranking must then fall back
    to the full key (flips, then flipped indices) and agree exactly, scores included."""
    from lpmtool.dcg.search import k_best_assignments_batch

    rng = np.random.default_rng(7)
    z = np.round(rng.normal(-1, 2, size=(4, 10)))
    z[:, 2] = z[:, 7] = -0.5
    for k in (1, 2, 4, 8):
        batched = k_best_assignments_batch(z, k)
        assert batched == [k_best_assignments(row, k) for row in z]


def test_explaining_lexicon_learns_from_one_occurrence():
    from lpmtool.dcg.hashing import token
    from lpmtool.dcg.lexicon import ExplainingLexicon

    v = {name: token(name) for name in ("red", "sphere", "soccer_ball", "3dof", "cuboid")}
    obs = [(["the", "red", "ball"], {v["red"], v["sphere"]}), (["the", "red", "block"], {v["red"], v["cuboid"]}),
           (["the", "ball"], {v["sphere"]}), (["the", "soccer", "ball"], {v["soccer_ball"]}),
           (["the", "farthest", "red", "block"], {v["3dof"], v["red"], v["cuboid"]}),
           (["the", "block"], {v["cuboid"]})]
    lex = ExplainingLexicon().fit(obs, {"value": set(v.values())})
    assert lex.meaning("ball").tolist() == [v["sphere"]]
    assert lex.meaning("farthest").tolist() == [v["3dof"]]  # seen once, explained by "red" and "block"
    assert lex.meaning("soccer").tolist() == [v["soccer_ball"]]
    assert lex.meaning("balls").tolist() == [v["sphere"]]  # an unseen plural uses its singular
    assert lex.meaning("the") is None


def test_sparse_bilinear_scoring_equals_the_dense_formulation():
    """The factor scores only the real (non-PAD) tokens; the result must be bit-identical to the dense
    formulation (a weight table over every distinct token, PAD's weight 0, gathered and summed per row)."""
    from lpmtool.dcg.factor import N_BUCKETS, LogLinearFactor

    rng = np.random.default_rng(2)
    factor = LogLinearFactor()  # every bucket weighted, so every conjunction counts
    factor.vocabulary_ = np.arange(N_BUCKETS)
    factor.coef_ = rng.normal(size=N_BUCKETS)
    factor.intercept_ = 0.0
    # distinct tokens, some sharing their low bits (the factor's direct-address slots), and many PADs
    shared_low = (rng.integers(1, 2**40, 6, dtype=np.uint64) << np.uint64(20)) | np.uint64(0xABC)
    pool = np.concatenate([rng.integers(1, 2**62, 30, dtype=np.uint64), shared_low, np.zeros(90, dtype=np.uint64)])
    phrase = np.unique(rng.integers(1, 2**62, 6, dtype=np.uint64))
    for shape in ((50, 9), (1, 1), (7, 0), (30, 4), (5, 3), (12, 5)):
        cand = rng.choice(pool, size=shape)
        if shape == (5, 3):
            cand[:] = 0  # nothing but PAD
        if shape == (12, 5):
            cand = rng.choice(pool[pool != 0], size=shape)  # no PAD at all
        if shape[1]:
            uniq, inverse = np.unique(cand, return_inverse=True)
            table = factor.weights(mix(phrase[:, None], uniq[None, :])).sum(axis=0)
            table[uniq == 0] = 0.0
            dense = table[inverse.reshape(shape)].sum(axis=1)
        else:
            dense = np.zeros(shape[0])
        got = factor.structural_part(phrase, cand)
        np.testing.assert_array_equal(got, dense)
        if cand.any():
            assert np.abs(got).max() > 0  # the comparison is not between two zero vectors


def test_asked_count_equals_isin():
    """`_asked_count` (equality tests, no sort) counts exactly the entries among the asked tokens, also for
    tokens whose low bits are PAD's or each other's."""
    from lpmtool.dcg.model import _asked_count

    rng = np.random.default_rng(3)
    pool = rng.integers(1, 2**63, size=40, dtype=np.uint64)
    pool[:5] &= ~np.uint64(4095)  # low bits 0, as PAD's
    pool[5:10] = (pool[5:10] & ~np.uint64(4095)) | (pool[10] & np.uint64(4095))  # one shared slot
    for size in (0, 1, 2, 3, 8, 16):
        ctoks = rng.choice(np.concatenate([pool, np.zeros(40, dtype=np.uint64)]), size=(30, 12))
        asked = np.unique(rng.choice(pool[:20], size=size))
        assert _asked_count(ctoks, asked).tolist() == np.isin(ctoks, asked).sum(axis=1).tolist()


def test_batched_k_best_equals_row_by_row_on_many_ties():
    """Rows with many equal costs (the SG's symmetric places and constants), every beam width up to 8 and rows
    shorter than the beam: the batched k-best (parent-sum scores, full key among the options at the cutoff)
    equals the row-by-row definition exactly."""
    from lpmtool.dcg.search import k_best_assignments_batch

    rng = np.random.default_rng(11)
    for n in (1, 2, 3, 5, 12):
        z = rng.choice([-2.0, -0.5, 0.5, 1.0, -1e-3, 3.25], size=(6, n))
        for k in (1, 2, 3, 4, 6, 8):
            assert k_best_assignments_batch(z, k) == [k_best_assignments(row, k) for row in z]
