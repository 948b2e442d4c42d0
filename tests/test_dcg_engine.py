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



def _dense_factor(rng: np.random.Generator, intercept: float):  # noqa: ANN202 - a LogLinearFactor
    """A factor with every bucket weighted (normal weights from `rng`), so every conjunction counts."""
    from lpmtool.dcg.factor import N_BUCKETS, LogLinearFactor

    factor = LogLinearFactor()
    factor.vocabulary_ = np.arange(N_BUCKETS)
    factor.coef_ = rng.normal(size=N_BUCKETS)
    factor.intercept_ = intercept
    return factor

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
    path = lpm.save(tmp_path / "lpm.npz")
    back = LanguagePerceptionModel.load(path)
    for ins in tiny:
        assert back.predict(ins.phrases) == lpm.predict(ins.phrases)
    with pytest.raises(BadInput, match="run `lpmtool train`"):
        LanguagePerceptionModel.load(tmp_path / "missing.npz")
    bad = tmp_path / "corrupt.npz"
    bad.write_bytes(b"not a model")
    with pytest.raises(BadInput, match="corrupt.npz: not an lpmtool model file.*lpmtool train"):
        LanguagePerceptionModel.load(bad)
    from lpmtool.models.sg import SymbolGroundingModel

    with pytest.raises(BadInput, match="holds a 'lpm' model, not a sg model"):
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


def test_least_confident_decisions_of_wide_rows_are_the_stable_argsort():
    """Rows from `_PARTITION_FROM` candidates on are partitioned, not sorted: the same indices in the same order,
    ties (many equal costs, at and below the m-th) broken by index as the stable sort does."""
    from lpmtool.dcg.search import _PARTITION_FROM, _least

    rng = np.random.default_rng(11)
    for n in (_PARTITION_FROM - 1, _PARTITION_FROM, 1000):
        for rows in (1, 4):
            for cost in (np.abs(rng.normal(0, 3, size=(rows, n))),
                         np.abs(rng.integers(-2, 3, size=(rows, n)).astype(float))):
                for m in (1, 4, 8):
                    assert np.array_equal(_least(cost, m), np.argsort(cost, axis=1, kind="stable")[:, :m])


def test_subset_scores_are_the_parent_sums_of_the_subset_steps():
    from lpmtool.dcg.search import _flip_subsets, _subset_scorer, _subset_steps

    rng = np.random.default_rng(3)
    for m in range(6):
        w = sorted(np.abs(rng.normal(0, 1, size=m)).tolist())
        b = -float(rng.random() * 10)
        acc = [0.0] * len(_flip_subsets(m)[0])
        for s, (parent, last) in _subset_steps(m):
            acc[s] = acc[parent] + w[last]
        assert [x.hex() for x in _subset_scorer(m)(b, w)] == [(b - a).hex() for a in acc]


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

    rng = np.random.default_rng(2)
    factor = _dense_factor(rng, 0.0)  # every bucket weighted, so every conjunction counts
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


def test_inference_leaves_no_reference_cycle(tiny, lpm, gc_sees_only_new_objects):
    """An inference's beams and memos are freed when it returns (no reference cycle for the garbage collector
    to find: a nested recursive trace function held them until a collection, and collections were most of the
    garbage collector's share of inference)."""
    import gc

    lpm.infer(tiny[0].phrases)
    gc.collect()
    was = gc.isenabled()
    gc.disable()
    try:
        for ins in tiny:
            lpm.infer(ins.phrases)
        assert gc.collect() == 0
    finally:
        if was:
            gc.enable()


def test_lexicon_expected_with_space_sets_and_after_refit():
    """`Lexicon.expected` gives the same with the space's values as arrays or as sets; its per-slot vocabulary
    sets are rebuilt after a refit and not pickled."""
    import pickle

    from lpmtool.dcg.lexicon import Lexicon

    obs = [(["red", "cube"], {1, 10}), (["red", "ball"], {1, 11}), (["blue", "cube"], {2, 10}),
           (["blue", "ball"], {2, 11}), (["red", "cube"], {1, 10}), (["blue", "ball"], {2, 11})]
    lex = Lexicon().fit(obs, {"colour": {1, 2}, "shape": {10}})
    space = {"colour": np.array([1, 2], dtype=np.uint64), "shape": np.array([10, 11], dtype=np.uint64)}
    sets = {s: frozenset(v.tolist()) for s, v in space.items()}
    for words in (["red", "cube"], ["blue", "ball"], ["the"], []):
        a, b, c = lex.expected(words, space), lex.expected(words, sets), lex.expected(words)
        assert {s: v.tolist() for s, v in a.items()} == {s: v.tolist() for s, v in b.items()}
        assert set(c) <= set(a)
    assert lex.expected(["blue", "ball"], space)["shape"].tolist() == [11]  # the space's value
    assert "shape" not in lex.expected(["blue", "ball"])  # not in the learned vocabulary
    assert "_allowed_sets" not in pickle.loads(pickle.dumps(lex)).__dict__
    lex.fit(obs, {"colour": {1, 2}, "shape": {10, 11}})
    assert lex.expected(["blue", "ball"])["shape"].tolist() == [11]  # the refit's vocabulary


def test_token_lexicon_expected_is_memoised_read_only_and_refit():
    import pickle

    from lpmtool.dcg.lexicon import TokenLexicon

    obs = [(["pick", "the"], np.array([5, 7], dtype=np.uint64)), (["pick", "a"], np.array([5, 9], dtype=np.uint64)),
           (["put"], np.array([8], dtype=np.uint64)), (["put", "it"], np.array([8, 3], dtype=np.uint64))]
    lex = TokenLexicon().fit(obs)
    memo: dict = {}
    got = lex.expected(["pick", "put"], memo)
    assert got.tolist() == [5, 8] and not got.flags.writeable
    assert lex.expected(("pick", "put"), memo) is got  # kept in the caller's memo, not on the lexicon
    assert lex.expected(("pick", "put")) is not got and lex.expected(("pick", "put")).tolist() == [5, 8]
    assert lex.expected(["the"], memo).size == 0
    assert pickle.loads(pickle.dumps(lex)).__dict__.keys() == lex.__dict__.keys()  # no memo of its own
    lex.fit(obs[2:] + [(["the"], np.array([1], dtype=np.uint64)), (["a"], np.array([2], dtype=np.uint64))])
    assert lex.expected(["pick", "put"], {}).tolist() == [8]  # the refit's (the DCG's fit makes a new memo)


def _sg_space(seed: int, n: int):
    from dcg_fixtures import random_world

    from lpmtool.models.sg import grounding_space

    return grounding_space(random_world(np.random.default_rng(seed), n))


def test_static_tokens_table_equals_its_parts():
    """`SymbolSpace.static_tokens` (a table of the space by lexical expectation and spelled values) is the
    attribute, lexical and spelled tokens side by side, read-only, and the same in a later inference."""
    from lpmtool.dcg.hashing import token

    space = _sg_space(4, 5)
    cases = [({}, ["the", "block"]), ({"color": np.array([token("red")], dtype=np.uint64)}, ["red", "thing"]),
             ({"color": np.array([token("red"), token("blue")], dtype=np.uint64),
               "geometry": np.array([token("sphere")], dtype=np.uint64)}, ["red", "or", "blue", "sphere"]),
             ({"color": np.array([token("purple")], dtype=np.uint64)}, ["purple", "left"])]
    for expected, words in cases * 2:
        space.begin_inference()
        matrix, ok, n_attr = space.static_tokens(expected, words)
        lex, ok_plain = space.lexical(expected)
        want = np.concatenate([space.attribute_tokens, lex, space.spelled(words)], axis=1)
        assert np.array_equal(matrix, want) and np.array_equal(ok, ok_plain)
        assert n_attr == space.attribute_tokens.shape[1]
        assert not matrix.flags.writeable and not ok.flags.writeable
    space.release()
    assert "_static_tables" not in space.__dict__


def test_match_blocks_equal_the_plain_definition():
    """A child's match block: candidate attribute a holds a value that attribute b has in one of the child's
    groundings (np.isin per pair), the pair's token for the child's type; also in a second inference."""
    space = _sg_space(7, 6)
    rng = np.random.default_rng(7)
    for _ in range(3):
        space.begin_inference()
        for size in (0, 1, 2, 4):
            idx = np.sort(rng.choice(len(space), size=size, replace=False)).astype(np.int64)
            for ctype in ("NP", "PP"):
                got = space.match_tokens([(ctype, idx)])
                want = np.zeros_like(got)
                for j, (a, b) in enumerate(space.match_pairs):
                    wanted = np.setdiff1d(space.values[b][idx], [0])
                    hit = np.isin(space.values[a], wanted) & (space.values[a] != 0)
                    want[hit, j] = space._match_token(j, ctype)
                assert np.array_equal(got, want)


def test_place_membership_gather_equals_the_transposed_gather():
    from lpmtool.models.sg_space import _place_membership_index

    space = _sg_space(3, 5)
    ex = space.extra
    rng = np.random.default_rng(3)
    for width in (1, 2, 3, 4):
        in_any = rng.random((ex["n_objects"], width)) < 0.5
        want = in_any[ex["place_ab"]].transpose(0, 2, 1).reshape(-1, 2 * width)
        assert np.array_equal(in_any.ravel()[_place_membership_index(ex, width)], want)


def test_phrase_scores_take_a_group_as_stacked_rows_or_as_its_blocks():
    """A group of combinations given as the list of its (n, K) blocks scores exactly as the blocks stacked;
    the asked grades by table (`_asked_codes`) and the sorted membership test (`_member_sorted`) equal their
    definitions."""
    from lpmtool.dcg.factor import _asked_codes, _member_sorted

    rng = np.random.default_rng(5)
    factor = _dense_factor(rng, 0.25)
    pool = np.concatenate([rng.integers(1, 2**62, 40, dtype=np.uint64), np.zeros(160, dtype=np.uint64)])
    asked_tokens = rng.integers(1, 2**62, 3, dtype=np.uint64)
    n = 20
    static = rng.choice(pool, size=(n, 6))
    lexical_tokens = np.unique(rng.integers(1, 2**62, 4, dtype=np.uint64))
    for n_asked in (0, 1, 3, 6):
        asked = np.unique(rng.choice(pool[:40], size=n_asked))
        blocks = [rng.choice(pool, size=(n, 11)) for _ in range(3)]
        ptoks = np.unique(rng.integers(1, 2**62, 5, dtype=np.uint64))
        other = rng.choice(pool, size=(n, 9))
        stacked = [(ptoks, np.concatenate(blocks), [10, 10, 10]), (ptoks[:3], other, [8])]
        listed = [(ptoks, list(blocks), [10, 10, 10]), (ptoks[:3], other, [8])]
        (l1, c1), p1 = factor.phrase_scores(lexical_tokens, static, stacked, asked, asked_tokens)
        (l2, c2), p2 = factor.phrase_scores(lexical_tokens, static, listed, asked, asked_tokens)
        assert l1.tobytes() == l2.tobytes() and c1.tolist() == c2.tolist()
        assert [p.tobytes() for p in p1] == [p.tobytes() for p in p2]
        values = rng.choice(np.concatenate([pool[:60], asked]), size=300)
        assert _member_sorted(values, asked).tolist() == np.isin(values, asked).tolist()
    for n_asked in (1, 2, 3, 7):
        share = np.arange(30) / n_asked
        want = np.where(share >= 1.0, 0, np.where(share >= 0.5, 1, 2))
        assert _asked_codes(n_asked, 30).tolist() == want.tolist()


def test_child_combinations_equal_the_sorted_product():
    """The `width` best child combinations: the product's sums (as `sum` adds them), best first, equal sums in
    lexicographic order of the choices (also with many ties)."""
    import random

    from lpmtool.dcg.search import Solution, child_combinations

    rng = random.Random(0)
    for _ in range(3000):
        beams = [[Solution(rng.choice([-1.0, -2.0, -0.5, rng.uniform(-5, 0)]), (), ())
                  for _ in range(rng.randint(1, 4))] for _ in range(rng.randint(0, 3))]
        for width in (1, 2, 4, 8):
            want = sorted(((sum(b[i].score for b, i in zip(beams, choice, strict=True)), choice)
                           for choice in itertools.product(*[range(len(b)) for b in beams])),
                          key=lambda c: (-c[0], c[1]))[:width] if beams else [(0.0, ())]
            assert child_combinations(beams, width) == want


def test_row_sums_equal_numpy_sums_bit_for_bit():
    """`_row_sums` (column additions below 8 columns) is ``sum(axis=1)`` exactly, signed zeros included."""
    from lpmtool.dcg.factor import _row_sums

    rng = np.random.default_rng(9)
    for k in range(0, 12):
        v = rng.normal(size=(200, k)) * 10 ** rng.uniform(-12, 12, size=(200, k))
        v[rng.random(v.shape) < 0.5] = 0.0
        v[rng.random(v.shape) < 0.2] = -0.0
        v[:3] = -0.0  # rows of negative zeros only
        assert _row_sums(v).tobytes() == v.sum(axis=1).tobytes()


def test_phrase_scores_with_a_read_only_static_matrix_score_as_a_writeable_one(gc_sees_only_new_objects):
    """A read-only static matrix (the SG's tables) is decomposed once and scored on its own
    (`_static_entries`): the scores are those of scoring it with the groups, also for a matrix of a single
    distinct token or none, and after the matrix is collected."""
    import gc

    from lpmtool.dcg.rows import _STATIC_ENTRIES

    rng = np.random.default_rng(6)
    factor = _dense_factor(rng, -0.5)
    pool = np.concatenate([rng.integers(1, 2**62, 30, dtype=np.uint64), np.zeros(100, dtype=np.uint64)])
    asked_tokens = rng.integers(1, 2**62, 3, dtype=np.uint64)
    n = 15
    lexical_tokens = np.unique(rng.integers(1, 2**62, 9, dtype=np.uint64))
    statics = [rng.choice(pool, size=(n, 18)), rng.choice(pool, size=(n, 5)), np.zeros((n, 4), dtype=np.uint64),
               np.where(rng.random((n, 6)) < 0.3, pool[0], np.uint64(0)), np.zeros((n, 0), dtype=np.uint64)]
    for static in statics:
        for n_asked in (0, 1, 4):
            asked = np.unique(rng.choice(np.concatenate([pool[:30], static.ravel()[static.ravel() != 0]]),
                                         size=n_asked)) if n_asked else np.zeros(0, dtype=np.uint64)
            groups = [(np.unique(rng.integers(1, 2**62, 7, dtype=np.uint64)), rng.choice(pool, size=(2 * n, 12)),
                       [11, 11]), (np.unique(rng.integers(1, 2**62, 3, dtype=np.uint64)),
                                   rng.choice(pool, size=(n, 9)), [8])]
            frozen = static.copy()
            frozen.flags.writeable = False
            for _ in range(2):  # (the second time from the kept decomposition)
                (l1, c1), p1 = factor.phrase_scores(lexical_tokens, static, groups, asked, asked_tokens)
                (l2, c2), p2 = factor.phrase_scores(lexical_tokens, frozen, groups, asked, asked_tokens)
                assert l1.tobytes() == l2.tobytes() and c1.tolist() == c2.tolist()
                assert [p.tobytes() for p in p1] == [p.tobytes() for p in p2]
            key = id(frozen)
            del frozen
            gc.collect()
            assert key not in _STATIC_ENTRIES or _STATIC_ENTRIES[key][0]() is not None


def test_memoised_token_weights_equal_the_table_sums():
    """The per-group token weights memoised for the process (`_memo_tables` for a handful of tokens,
    `_group_weights` for many) are the column sums of a fresh table, bit for bit, whatever tokens were weighed
    before; they live in the DCG's `InferenceMemo`, never on the factor (so never pickled with it)."""
    import pickle

    from lpmtool.dcg.domain import InferenceMemo

    rng = np.random.default_rng(8)
    factor = _dense_factor(rng, 0.0)
    memo = InferenceMemo()
    groups = [np.unique(rng.integers(1, 2**62, size, dtype=np.uint64)) for size in (1, 3, 9, 12)]
    pool = rng.integers(1, 2**62, 400, dtype=np.uint64)
    for _ in range(12):
        for u in (2, 3, 10, 40, 300):
            distinct = rng.choice(pool, size=u, replace=False)
            fresh = [factor.weights(mix(p[:, None], distinct[None, :])).sum(axis=0) for p in groups]
            small = factor._memo_tables(groups, distinct, memo.weights)
            large = [factor._group_weights(p, distinct, memo.sorted_weights) for p in groups]
            for f, a, b in zip(fresh, small, large, strict=True):
                assert f.tobytes() == a.tobytes() == b.tobytes()
    assert memo.weights and memo.sorted_weights
    before = set(factor.__dict__)
    assert set(pickle.loads(pickle.dumps(factor)).__dict__) <= before and not any("memo" in k for k in before)


def test_virtual_row_sums_equal_the_dense_sums_bit_for_bit():
    """`_virtual_row_sums` sums the rows of the matrix a `SplitRows` body stands for (its columns, PAD, its last
    column at `q`) as numpy sums the dense rows, signed zeros included, for every width (8 to 128: the lanes;
    others: the dense fallback) and asked column inside the lanes or after them."""
    from lpmtool.dcg.factor import _virtual_row_sums

    rng = np.random.default_rng(12)
    for width in range(1, 140, 3):
        for d in sorted({0, 1, 7, 8, 9, 16, 17, width // 2, width - 1}):
            for q in sorted({d, (d + width) // 2, width - 1}):
                if not d <= q < width:
                    continue
                vals = rng.normal(size=(23, d + 1)) * 10 ** rng.uniform(-9, 9, size=(23, d + 1))
                vals[rng.random(vals.shape) < 0.4] = 0.0
                vals[rng.random(vals.shape) < 0.1] = -0.0
                vals[:2] = -0.0
                dense = np.zeros((23, width))
                dense[:, :d] = vals[:, :d]
                dense[:, q] = vals[:, d]
                assert _virtual_row_sums(vals, width, q).tobytes() == dense.sum(axis=1).tobytes(), (width, d, q)


def test_phrase_scores_of_split_rows_are_those_of_their_dense_matrices():
    """A group of `SplitRows` members (one width, or members of different widths and body widths) scores as the
    dense matrices they stand for: the same asked counts and grades, the same sums, bit for bit."""
    from lpmtool.dcg.factor import SplitRows

    rng = np.random.default_rng(13)
    factor = _dense_factor(rng, -0.25)
    pool = np.concatenate([rng.integers(1, 2**62, 40, dtype=np.uint64), np.zeros(120, dtype=np.uint64)])
    asked_tokens = rng.integers(1, 2**62, 3, dtype=np.uint64)
    n, h = 40, 6
    static = rng.choice(pool, size=(n, 7))
    static.flags.writeable = False
    lexical_tokens = np.unique(rng.integers(1, 2**62, 5, dtype=np.uint64))

    def member(width: int, body_data: int) -> SplitRows:
        head = rng.choice(pool, size=(h, width))
        head[:, -1] = 0
        body = np.zeros((n - h, body_data + 1), dtype=np.uint64)
        body[:, :body_data] = rng.choice(pool, size=(n - h, body_data))
        return SplitRows(head, body, width)

    for shapes in ([(30, 12)], [(30, 12)] * 3, [(30, 12), (26, 12), (30, 9)], [(12, 11), (9, 3)], [(64, 20)] * 2):
        for n_asked in (0, 1, 5):
            asked = (np.unique(rng.choice(pool[:40], size=n_asked)) if n_asked
                     else np.zeros(0, dtype=np.uint64))
            members = [member(w, d) for w, d in shapes]
            widths = [m.shape[1] - 1 for m in members]
            ptoks = np.unique(rng.integers(1, 2**62, 6, dtype=np.uint64))
            split = [(ptoks, members, widths)]
            width = max(widths) + 1
            stacked = np.zeros((len(members) * n, width), dtype=np.uint64)
            for j, m in enumerate(members):
                stacked[j * n:(j + 1) * n, :m.shape[1]] = m.dense()
            dense = [(ptoks, stacked, widths)]
            (l1, c1), p1 = factor.phrase_scores(lexical_tokens, static, split, asked, asked_tokens)
            (l2, c2), p2 = factor.phrase_scores(lexical_tokens, static, dense, asked, asked_tokens)
            assert l1.tobytes() == l2.tobytes() and c1.tolist() == c2.tolist()
            assert [p.tobytes() for p in p1] == [p.tobytes() for p in p2], (shapes, n_asked)
