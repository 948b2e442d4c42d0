"""The symbol grounding model on hand-built world models, and the LPM configuring the perception pipeline."""

from __future__ import annotations

import numpy as np
import pytest
from dcg_fixtures import LPM_TEXTS, lpm_instruction, sg_examples, world

from lpmtool.language import parse_phrases
from lpmtool.models.lpm import LanguagePerceptionModel
from lpmtool.models.sg import SymbolGroundingModel, grounding_space
from lpmtool.symbols import constant_symbols


@pytest.fixture(scope="module")
def sg():
    return SymbolGroundingModel().fit(sg_examples(0, 60, 8))


def _constraints(model, text, wm):
    return sorted(model.ground(parse_phrases(text), wm).constraints)


def test_grounds_held_out_instructions(sg):
    test = sg_examples(1, 30, 8)
    ok = [sorted(sg.ground(p, wm).constraints) == sorted(n["/"]) for p, wm, n in test]
    assert np.mean(ok) >= 0.9


def test_leftmost_of_the_described_objects(sg):
    wm = world([("blue", "cylinder", 0.0, 0.30, 0.05), ("blue", "cylinder", 0.1, 0.10, 0.05),
                ("blue", "cylinder", -0.1, -0.2, 0.05), ("red", "cylinder", 0.0, 0.42, 0.05),
                ("blue", "cuboid", 0.2, 0.40, 0.05), ("green", "sphere", -0.2, 0.0, 0.05)])
    # c4 (red) and c5 (a blue cube) are further left, but not blue gears
    assert _constraints(sg, "pick up the leftmost blue gear", wm) == ["constraint:pick(c1)"]
    assert _constraints(sg, "pick up the rightmost blue gear", wm) == ["constraint:pick(c3)"]
    assert _constraints(sg, "put the green ball near the red gear", wm) == ["constraint:place(c6,near,c4)"]


def test_nothing_matches_gives_no_constraint(sg):
    wm = world([("blue", "cuboid", 0.0, 0.3, 0.05), ("red", "sphere", 0.1, -0.2, 0.05)])
    g = sg.ground(parse_phrases("pick up the green gear"), wm)
    assert g.constraints == []
    assert "nothing in the world model matches 'the green gear'" in g.message


def test_handles_properties_an_adaptive_world_model_did_not_compute(sg):
    wm = world([("blue", "cuboid", 0.0, 0.3, 0.05), ("blue", "sphere", 0.1, -0.2, 0.05)])
    del wm.objects[1].properties["geometry"]  # e.g. gd:cuboid|cd:blue ran only where it was needed
    assert _constraints(sg, "pick up the blue cube", wm) == ["constraint:pick(c1)"]


def test_symbol_space_and_cost_grow_with_the_world_model():
    small = world([("blue", "cuboid", 0.0, 0.1 * i, 0.05) for i in range(2)])
    big = world([("blue", "cuboid", 0.0, 0.05 * i, 0.05) for i in range(12)])
    for wm in (small, big):
        n = len(wm.objects)
        assert len(grounding_space(wm)) == n + len(constant_symbols()) + n + 3 * n * (n - 1)


def test_grounding_is_deterministic_and_reports_timings(sg):
    small = sg_examples(0, 15, 6)
    one, two = SymbolGroundingModel().fit(small), SymbolGroundingModel().fit(small)
    assert np.array_equal(one.dcg_.factor_.coef_, two.dcg_.factor_.coef_)
    p, wm, _ = sg_examples(5, 1, 10)[0]
    a, b = sg.ground(p, wm), sg.ground(p, wm)
    assert a.constraints == b.constraints and a.nodes == b.nodes
    assert len(a.timings["per_phrase_s"]) == len(p.addresses()) and a.timings["total_s"] > 0


def test_lpm_output_configures_the_pipeline():
    from _perception_synth import demo_scene, render

    from lpmtool.perception import Pipeline

    lpm = LanguagePerceptionModel().fit([lpm_instruction(t) for t in LPM_TEXTS])
    symbols = lpm.predict(parse_phrases("pick up the green cube"))
    assert sorted(symbols) == ["cd:green", "gd:cuboid|cd:green"]
    observation, _ = render(demo_scene())
    wm = Pipeline().perceive(observation, symbols)
    assert wm.configuration == symbols
    assert len(wm.objects) == 1 and wm.objects[0].get("color") == "green"
    # the geometry element's own fit finds the box; the class it reports comes from the label's kind when the
    # label network is confident (lpmtool.perception.recognition), which this out-of-catalogue primitive is not
    # bound by, so the element's ranking is what is checked
    scores = wm.objects[0].get("geometry_scores")
    assert max(scores, key=scores.get) == "cuboid"


def test_description_semantics_are_learned(sg):
    from lpmtool.dcg.hashing import token
    from lpmtool.models.sg_features import object_arrays

    sem = sg.semantics_
    assert ("color", token("blue")) in sem.meanings("blue")
    assert ("geometry", token("cylinder")) in sem.meanings("gear")
    assert sem.superlatives_.get("leftmost") == ("y", True)
    assert sem.meanings("gears") == sem.meanings("gear")  # a plural borrows its stem's meaning
    wm = world([("blue", "cylinder", 0.0, 0.30, 0.05), ("blue", "cylinder", 0.1, 0.10, 0.05),
                ("red", "cylinder", 0.0, 0.42, 0.05)])
    ok, _, _ = sem.matches(["the", "blue", "gear"], object_arrays(wm))
    assert ok.tolist() == [True, True, False]


def test_inference_reproduces_the_stored_outputs(sg):
    """Regression on stored outputs: `tests/fixtures/sg_expected_outputs.json` holds the groundings and scores
    of the fixture model (trained as in the `sg` fixture) on 30 held-out instructions at beam widths 1 and 4,
    made by the engine before its speed work (commit 13877fe). Faster inference must give the same nodes and
    the same scores (to float rounding). Regenerate it only when a change is meant to change the model. (The
    scores were regenerated once since, when Γ^S gained the four object-kind labels `label:cup|gear|cube|ball`:
    four more constant candidates change the fitted weights slightly; every stored node map stayed the same; and
    again when constants a child expressed got their own membership tokens, `c:in@<type>`; and with SG
    features 8: order among the described objects only in phrases with a superlative word, and the lexicon
    taking the semantics' disjunctive meanings ("box"): every stored node map stayed the same.)"""
    import json
    from pathlib import Path

    stored = json.loads((Path(__file__).parent / "fixtures" / "sg_expected_outputs.json").read_text())
    held_out = sg_examples(1, 30, 8)
    assert len(stored) == 2 * len(held_out)
    for want in stored:
        phrases, wm, _ = held_out[want["example"]]
        got = sg.dcg_.infer(phrases, wm, beam_width=want["beam_width"])
        assert got.nodes == want["nodes"]
        assert got.score == pytest.approx(want["score"], rel=1e-9, abs=1e-12)


def _extremes_by_sorting(values, groups, largest):
    """The plain definition the vectorised `group_extremes` replaces: per group, a lexicographic sort."""
    n = values.size
    out = np.zeros(n, dtype=bool)
    valid = ~np.isnan(values)
    if not valid.any():
        return out
    sizes = np.bincount(groups[valid], minlength=int(groups.max()) + 1)
    valid &= sizes[groups] >= 2
    key = np.where(valid, values if largest else -values, -np.inf)
    order = np.lexsort((np.arange(n)[::-1], key, groups))  # ties: the lower index wins
    g = groups[order]
    winners = order[np.r_[g[1:] != g[:-1], True]]
    out[winners[valid[winners]]] = True
    return out


def test_static_extremes_equal_a_sort_per_group():
    from lpmtool.models.sg_features import (
        DIRECTIONS,
        PROPERTIES,
        STATIC_GROUPS,
        extreme_columns,
        group_extremes,
        same_group,
        static_object_tokens,
    )

    rng = np.random.default_rng(11)
    for n in (0, 1, 2, 5, 17):
        # few distinct values: ties and shared groups; NaN and PAD (0) for what perception did not compute
        arrays = {k: rng.choice([0.1, 0.2, 0.3, np.nan], size=n) for k in ("x", "y", "size")}
        arrays.update({p: rng.choice(np.array([0, 11, 12], dtype=np.uint64), size=n)
                       for p in ("color", "geometry", "label")})
        same = np.stack([same_group(arrays, props, n) for _, props in STATIC_GROUPS])
        got = group_extremes(arrays, same)
        for g, (_, props) in enumerate(STATIC_GROUPS):
            codes = (np.unique(np.stack([arrays[p] for p in props], axis=1), axis=0, return_inverse=True)[1].ravel()
                     if props and n else np.zeros(n, dtype=np.int64))
            for d, (_, key, largest) in enumerate(DIRECTIONS):
                np.testing.assert_array_equal(got[g, d], _extremes_by_sorting(arrays[key], codes, largest))
        # among some members only (the described objects, the children's): non-members count as unknown
        members = rng.random(n) < 0.6
        keys = np.stack([arrays[k] if largest else -arrays[k] for _, k, largest in DIRECTIONS]).reshape(len(DIRECTIONS), n)
        ranks = np.arange(1, len(DIRECTIONS) + 1, dtype=np.uint64)
        cols = extreme_columns(keys, ~np.isnan(keys), members, ranks)
        for d, (_, key, largest) in enumerate(DIRECTIONS):
            want = _extremes_by_sorting(np.where(members, arrays[key], np.nan), np.zeros(n, dtype=np.int64), largest)
            np.testing.assert_array_equal(cols[:, d] == ranks[d], want)
        arrays["region"] = np.zeros(n, dtype=np.uint64)
        tokens = static_object_tokens(arrays, n)  # an empty world model too (nothing perceived)
        assert tokens.shape == (n, len(STATIC_GROUPS) * len(DIRECTIONS) + len(PROPERTIES) + 2)
        assert (tokens[:, :len(DIRECTIONS)] != 0).tolist() == got[0].T.tolist()


def test_the_space_is_kept_per_world_model_and_rebuilt_when_it_changes(sg):
    """`world_model_space` keeps one world model's space for later inferences on it; inference on the kept
    space gives what a fresh one gives (same nodes, same score), and replacing or deleting a property, or adding
    an object, rebuilds it."""
    import copy

    from lpmtool.models.sg import world_model_space
    from lpmtool.world_model import PerceivedObject

    wm = world([("green", "sphere", -0.2, 0.0, 0.05), ("red", "cylinder", 0.0, 0.42, 0.05),
                ("blue", "cuboid", 0.2, 0.40, 0.05), ("red", "cylinder", 0.1, -0.3, 0.05)])
    phrases = parse_phrases("put the green ball near the red gear")

    def same_as_fresh() -> None:
        got, want = sg.dcg_.infer(phrases, wm), sg.dcg_.infer(phrases, copy.deepcopy(wm))
        assert (got.nodes, got.score) == (want.nodes, want.score)

    first = sg.dcg_.infer(phrases, wm)
    space = world_model_space(wm)
    assert world_model_space(wm) is space
    again = sg.dcg_.infer(phrases, wm)
    assert (again.nodes, again.score) == (first.nodes, first.score)
    same_as_fresh()
    wm.objects[1].properties["color"] = "blue"  # the red gear near the ball is no longer red
    assert world_model_space(wm) is not space
    same_as_fresh()
    assert sg.dcg_.infer(phrases, wm).nodes != first.nodes
    space = world_model_space(wm)
    del wm.objects[3].properties["geometry"]
    assert world_model_space(wm) is not space
    same_as_fresh()
    space = world_model_space(wm)
    wm.objects.append(PerceivedObject(id="c9", properties={"color": "red", "geometry": "cylinder"}))
    assert len(world_model_space(wm)) > len(space)
    same_as_fresh()


def test_small_extremes_equal_the_vectorised_definition():
    """Inference's plain-Python extremes (`_extreme_columns_small`) equal `extreme_columns` on world models
    with unknown positions and sizes, ties and every kind of member group."""
    from lpmtool.dcg.hashing import PAD
    from lpmtool.models.sg_features import extreme_columns
    from lpmtool.models.sg_space import _EXTREME_CHILD, _extreme_columns_small, grounding_space

    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 6, 9):
        wm = world([("blue", "cuboid", float(rng.choice([0.0, 0.1, 0.2])), float(rng.choice([-0.2, 0.0, 0.2])),
                     float(rng.choice([0.04, 0.06]))) for _ in range(n)])
        for o in wm.objects[: n // 3]:  # properties an adaptive world model did not compute
            del o.properties["position"], o.properties["aabb"]
        space = grounding_space(wm)
        ex = space.extra
        for _ in range(12):
            members = rng.random(n) < 0.6
            want = extreme_columns(ex["keys"], ex["known_keys"], members, _EXTREME_CHILD)
            got = _extreme_columns_small(space, members, _EXTREME_CHILD)
            assert got.tolist() == want.tolist()
            assert (got != PAD).any() or (want == PAD).all()


def test_a_kept_space_is_dropped_with_its_world_model(sg, gc_sees_only_new_objects):
    """The spaces kept per world model do not outlive it: memory follows the live world models."""
    import gc

    from lpmtool.models import sg_space as sg_module

    wm = world([("green", "sphere", -0.2, 0.0, 0.05), ("red", "cylinder", 0.0, 0.42, 0.05)])
    sg.ground(parse_phrases("pick up the green ball"), wm)
    key = id(wm)
    assert key in sg_module._SPACES
    del wm
    gc.collect()
    assert key not in sg_module._SPACES


def test_order_among_the_described_objects_only_with_a_superlative_word(sg):
    """"the blue gear" is not "the leftmost blue gear": the extremes among the objects its words describe are
    tokens of phrases with a superlative word (a JJS) only, so an order learned elsewhere cannot pick one of
    several equal matches (which reference semantics must report as ambiguous)."""
    from lpmtool.dcg.hashing import PAD
    from lpmtool.models.sg import world_model_space

    wm = world([("blue", "cylinder", 0.0, 0.30, 0.05), ("blue", "cylinder", 0.1, 0.10, 0.05),
                ("red", "cylinder", 0.0, 0.42, 0.05)])
    domain = sg.dcg_.domain
    assert domain.ordered_only_by_superlatives
    columns = {}
    for text in ("pick up the blue gear", "pick up the leftmost blue gear"):
        np_leaf = next(p for p in parse_phrases(text).walk() if p.type == "NP" and not p.children)
        space = world_model_space(wm)
        space.begin_inference()
        lex, _ = domain._phrase_columns(space, np_leaf, np.ones(len(space), dtype=bool))
        columns[text] = lex
    assert (columns["pick up the blue gear"] == PAD).all()
    assert (columns["pick up the leftmost blue gear"] != PAD).any()


def test_the_lexicon_takes_the_disjunctive_meanings_of_the_semantics():
    """A noun for one of a few kinds ("box": a crackers box or a pudding box) shows no single value in nearly
    all its uses, so the DCG's lexicon alone learns nothing for it; the SG's lexicon takes the semantics'
    disjunction (of a noun, in one slot), and leaves the words it learned itself as they were."""
    from lpmtool.dcg.hashing import token
    from lpmtool.models.sg import _DisjunctiveLexicon
    from lpmtool.models.sg_features import Semantics

    crackers, pudding, red = token("crackers_box"), token("pudding_box"), token("red")
    sem = Semantics()
    white = token("white")
    sem.properties_ = {"box": [("label", crackers), ("label", pudding)], "red": [("color", red)],
                       "all": [("color", red), ("color", white)],  # noise of a small training set
                       "chips": [("color", red), ("label", crackers)]}  # two slots: a conjunction
    sem.nouns_ = frozenset({"box", "cube"})
    obs = [(["the", "red", "box"], {red, crackers}), (["the", "box"], {pudding}), (["the", "box"], {crackers}),
           (["the", "red", "cube"], {red}), (["all", "the", "box"], {white}), (["all", "the", "cube"], {red})]
    lexicon = _DisjunctiveLexicon(sem).fit(obs, {"label": {crackers, pudding}, "color": {red, white}})
    assert sorted(lexicon.kinds_["box"][1].tolist()) == sorted([crackers, pudding])
    assert "all" not in lexicon.kinds_ and "chips" not in lexicon.kinds_  # only a noun's kinds, in one slot
    assert lexicon.meanings_["red"].tolist() == [red]
    assert sorted(lexicon.expected(["the", "red", "box"])["label"].tolist()) == sorted([crackers, pudding])
    assert lexicon.expected(["the", "red", "box"])["color"].tolist() == [red]
    lexicon.meanings_["crackers"] = np.array([crackers], dtype=np.uint64)  # another word speaks of the label:
    assert lexicon.expected(["the", "crackers", "box"])["label"].tolist() == [crackers]  # it alone decides
    assert lexicon.semantics is None  # not saved twice with the model


def test_split_context_matrices_ground_as_the_dense_ones(sg, monkeypatch):
    """Inference's context matrices split into object rows and narrow other rows (`SplitRows`, used on large
    world models) give the groundings and the scores, bit for bit, of the dense matrices; and a split matrix
    is the dense one it stands for."""
    from lpmtool.dcg.factor import SplitRows
    from lpmtool.models import sg_space as sg_module

    held_out = sg_examples(1, 12, 8)
    runs = {}
    for label, threshold in (("dense", 1 << 62), ("split", 0)):
        monkeypatch.setattr(sg_module, "_SPLIT_FROM", threshold)
        runs[label] = [sg.dcg_.infer(phrases, wm) for phrases, wm, _ in held_out]
    for dense, split in zip(runs["dense"], runs["split"], strict=True):
        assert dense.nodes == split.nodes and dense.score == split.score
    # the matrices themselves, for one phrase with children
    phrases, wm, _ = held_out[0]
    space = sg_module.world_model_space(wm)
    space.begin_inference()
    domain = sg.dcg_.domain
    phrase = next(p for p in phrases.walk() if p.children)
    children = [(c, np.arange(min(2, space.extra["n_objects"]), dtype=np.int64)) for c in phrase.children]
    ok = np.ones(len(space), dtype=bool)
    sources = [(c.type, i) for c, i in children]
    monkeypatch.setattr(sg_module, "_SPLIT_FROM", 0)
    split = domain.dynamic_tokens(space, phrase, children, ok, sources, {}, 1)
    assert isinstance(split, SplitRows)
    lead = len(space.match_pairs) * len(sources)
    dense = domain._context(space, phrase, children, ok, lead, 1)
    space.match_tokens(sources, out=dense[:, :lead])
    assert np.array_equal(split.dense(), dense)


def test_describing_a_few_objects_in_plain_python_equals_the_array_definition(sg, monkeypatch):
    """`Semantics.describe` over a handful of objects (plain Python, `_describe_small`) gives the columns of
    the array definition, with unknown properties (PAD values, NaN positions), superlatives, and words that
    mean nothing or contradict each other."""
    from lpmtool.dcg.hashing import PAD
    from lpmtool.models import sg_features
    from lpmtool.models.sg_features import object_arrays

    sem = sg.semantics_
    rng = np.random.default_rng(4)
    phrases = [["the", "blue", "gear"], ["the", "leftmost", "red", "cube"], ["the", "rightmost", "object"],
               ["red", "blue", "ball"], ["the"], ["the", "biggest", "gear"], ["nothing", "known"]]
    for _ in range(40):
        objects = [(str(rng.choice(["blue", "red", "green"])), str(rng.choice(["cylinder", "cuboid", "sphere"])),
                    float(rng.uniform(0, 0.5)), float(rng.uniform(0, 0.5)), 0.05) for _ in range(rng.integers(1, 8))]
        arrays = object_arrays(world(objects))
        for slot in ("color", "geometry"):  # properties an adaptive world model did not compute
            if slot in arrays and rng.random() < 0.3:
                arrays[slot] = np.where(rng.random(arrays[slot].size) < 0.5, PAD, arrays[slot])
        if rng.random() < 0.3:
            arrays["y"] = np.where(rng.random(arrays["y"].size) < 0.4, np.nan, arrays["y"])
        for words in phrases:
            small = sem.describe(words, arrays)
            monkeypatch.setattr(sg_features, "_SMALL_WORLD", -1)
            dense = sem.describe(words, arrays)
            monkeypatch.setattr(sg_features, "_SMALL_WORLD", 24)
            assert len(small) == len(dense)
            for a, b in zip(small, dense, strict=True):
                assert a.dtype == b.dtype == np.uint64 and a.tolist() == b.tolist(), words
