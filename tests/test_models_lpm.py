"""The LPM's explanation features (how a candidate explains a phrase's meanings and words) and what they buy:
generalisation from a small training set to a symbol never seen in training."""

from __future__ import annotations

import numpy as np
import pytest

from lpmtool.corpus import load_corpus
from lpmtool.dcg.hashing import token
from lpmtool.language import parse_phrases
from lpmtool.models.lpm import LanguagePerceptionModel, _structure, perceptual_symbol_space


def _lookup(meanings: dict[str, list[str]]):
    """A lexicon lookup over value names, as the learned lexicon returns value hashes."""
    table = {w: np.array(sorted(token(v) for v in vs), dtype=np.uint64) for w, vs in meanings.items()}
    return table.get


def _codes(words: list[str], meanings: dict[str, list[str]]) -> tuple[dict[str, int], dict[str, int]]:
    st, space = _structure(), perceptual_symbol_space()
    ev, cv = space.values["element_value"], space.values["condition_value"]
    lookup = _lookup(meanings)
    meant = np.unique(np.concatenate([lookup(w) for w in words if lookup(w) is not None]))
    by_value = st._explanation(ev, cv, meant)
    by_word, _ = st._word_explanation(space, words, lookup, ev, cv)
    return ({n: int(by_value[i]) for i, n in enumerate(space.names)},
            {n: int(by_word[i]) for i, n in enumerate(space.names)})


def test_a_colour_alone_is_dominated_by_the_joint_symbol_that_explains_both_words():
    value, word = _codes(["the", "green", "cube"], {"green": ["green"], "cube": ["cuboid"]})
    # complete (4), nothing left (0), not dominated (0)
    assert value["gd:cuboid|cd:green"] == 4
    # complete, leaves "cube" to another symbol (2), dominated by gd:cuboid|cd:green (1)
    assert value["cd:green"] == 4 + 2 + 1
    assert word["gd:cuboid|cd:green"] == 16
    assert word["cd:green"] == 16 + 4 * 1 + 2
    # a joint symbol with a colour the words do not mean is incomplete
    assert value["gd:cuboid|cd:red"] & 4 == 0


def test_two_independent_symbols_that_no_symbol_joins_are_both_undominated():
    value, _ = _codes(["the", "biggest", "ball"], {"biggest": ["non_oriented"], "ball": ["sphere"]})
    assert value["bd:non_oriented"] == 4 + 2  # complete, leaves "ball", not dominated
    assert value["gd:sphere"] == 4 + 2


def test_words_tell_apart_labels_a_value_count_cannot():
    # "box" learned as crackers_box, "pudding" never seen: it and "box" spell pudding_box
    _, word = _codes(["the", "orange", "pudding", "box"], {"orange": ["orange"], "box": ["crackers_box"]})
    assert word["ld:pudding_box|cd:orange"] == 16  # every word explained
    # "pudding" unexplained, and dominated by the pudding box, which explains every word
    assert word["ld:crackers_box|cd:orange"] == 16 + 4 * 1 + 2
    assert word["cd:orange"] & 2  # dominated


def _small_training_set():
    """The first 20 committed instructions without "white bleach": "bleach cleanser" is seen once, alone."""
    return [x for x in load_corpus().instructions if "white bleach" not in x.text][:20]


@pytest.fixture(scope="module")
def small_lpm():
    return LanguagePerceptionModel().fit(_small_training_set())


def test_a_small_training_set_generalises_to_an_unseen_joint_symbol(small_lpm):
    ins = _small_training_set()
    assert not any("ld:bleach_cleanser|cd:white" in s for x in ins for s in x.perceptual.values())
    phrases = parse_phrases("pick up the white bleach cleanser")
    noun = next(p for p in phrases.walk() if p.type == "NP")
    inf = small_lpm.infer(phrases)
    # the joint symbol explains both meanings; "cd:white" alone is dominated by it (without the explanation
    # features this model grounds the noun phrase to nothing)
    assert inf.nodes[noun.address] == ["ld:bleach_cleanser|cd:white"]
    assert "pd:6dof|cd:white" in inf.root


def test_training_the_small_model_is_deterministic(small_lpm):
    again = LanguagePerceptionModel().fit(_small_training_set())
    assert np.array_equal(again.dcg_.factor_.coef_, small_lpm.dcg_.factor_.coef_)
    phrases = parse_phrases("put the white soccer ball near the chips can")
    assert again.predict(phrases) == small_lpm.predict(phrases)


def test_described_words_follow_the_head_chain_not_the_modifiers():
    from lpmtool.models.lpm import _described_words

    phrases = parse_phrases("pick up all the balls on your left")
    obj = next(p for p in phrases.walk() if p.type == "NP")  # NP(all NP(NP(the balls) PP(on your left)))
    assert _described_words(obj) == ["all", "the", "balls"]
    place = parse_phrases("put the cup near the green ball")
    pp = next(p for p in place.walk() if p.type == "PP")
    assert _described_words(pp) == ["near", "the", "green", "ball"]


@pytest.fixture(scope="module")
def corpus_lpm():
    return LanguagePerceptionModel().fit(load_corpus().instructions)


def test_a_pose_goes_on_the_kind_the_words_mean_when_the_description_is_deeper_than_the_head(corpus_lpm):
    # "all the Xs on your left" never occurs in the corpus: the head the engine shows the verb phrase (the NP
    # with the region) holds only rd:left; the pose on the spheres comes from what "balls" means
    texts = [x.text for x in load_corpus().instructions]
    assert not any("all the" in t and (" on your " in t or " in the middle" in t) for t in texts)
    for text, pose in [("pick up all the balls on your left", "pd:6dof|gd:sphere"),
                       ("pick up all the cubes on your right", "pd:6dof|ld:cube")]:
        root = corpus_lpm.predict(parse_phrases(text))
        assert pose in root and ("rd:left" in root or "rd:right" in root), (text, root)
    # the colour still takes the pose when the words say one (the guide's rule), and the seen case is unchanged
    root = corpus_lpm.predict(parse_phrases("pick up all the green balls in the middle"))
    assert "pd:6dof|cd:green" in root and "pd:6dof|gd:sphere" not in root
    assert corpus_lpm.predict(parse_phrases("pick up all the balls")) == ["pd:6dof|gd:sphere"]


def test_a_model_trained_with_other_features_is_refused_in_one_line(corpus_lpm, tmp_path):
    from lpmtool.errors import BadInput

    for version in (6, 7, 9):  # older feature versions (once scored by a compatibility table) and a newer one
        corpus_lpm.features_version_ = version
        try:
            corpus_lpm.save(tmp_path / f"v{version}.npz")
        finally:
            corpus_lpm.features_version_ = LanguagePerceptionModel.FEATURES
        with pytest.raises(BadInput, match=rf"v{version}.npz: language-perception model trained with features "
                                           rf"version {version} \(this lpmtool reads 8\); run `lpmtool train`"):
            LanguagePerceptionModel.load(tmp_path / f"v{version}.npz")
    assert LanguagePerceptionModel.load(corpus_lpm.save(tmp_path / "now.npz")).features_version_ == 8


def test_the_head_read_from_words_is_memoised_per_lexicon_and_equals_meant_head():
    st = _structure()
    lookup = _lookup({"balls": ["sphere"], "green": ["green"]})
    lexicon = object()
    for words in (["all", "the", "balls"], ["the", "green", "balls"], ["the", "thing"]):
        parts = [m for m in map(lookup, words) if m is not None]
        want = st.meant_head(np.unique(np.concatenate(parts))) if parts else None
        got = st.head_of_words(lexicon, lookup, words)
        assert (got is None) == (want is None) and (got is None or np.array_equal(got, want))
        assert st.head_of_words(lexicon, lookup, words) is got  # the memo's answer
    # another lexicon: the memo is dropped, not read with other meanings
    other = _lookup({"balls": ["cuboid"]})
    got = st.head_of_words(object(), other, ["all", "the", "balls"])
    assert np.array_equal(got, st.meant_head(other("balls")))


def test_child_structure_tokens_with_tail_columns_are_the_tokens_then_pad():
    st = _structure()
    children = [("NP", np.array([3, 40], dtype=np.int64), np.array([3], dtype=np.int64)),
                ("PP", np.array([7], dtype=np.int64), np.array([7], dtype=np.int64))]
    plain, tailed = st.tokens(children), st.tokens(children, 1)
    assert tailed.shape == (plain.shape[0], plain.shape[1] + 1)
    assert np.array_equal(tailed[:, :-1], plain) and not tailed[:, -1].any()
    assert not tailed.flags.writeable and st.tokens(children, 1) is tailed


def test_an_unconditioned_pose_goes_on_a_landmark_nothing_identifies(corpus_lpm):
    # "near the largest object": every object is a candidate landmark, so each needs a position (the guide's
    # pd:3dof alone). The corpus shows it once ("put the cheezit box near the largest object"); features 8
    # carry it to other objects and superlatives, where 7 dropped it (the landmark's pose is then missing and
    # Υ* holds only the placed object's colour or kind)
    for text, placed in [("put the chips can near the largest object", "pd:6dof|ld:chips_can"),
                         ("put the red cube near the biggest object", "pd:6dof|cd:red")]:
        root = corpus_lpm.predict(parse_phrases(text))
        assert "pd:3dof" in root and "bd:oriented" in root and placed in root, (text, root)
    # a landmark the words identify takes the conditioned pose, not the free one
    root = corpus_lpm.predict(parse_phrases("put the chips can near the green ball"))
    assert "pd:3dof" not in root and any(s.startswith("pd:3dof|") for s in root), root


def test_the_free_pose_token_marks_only_unconditioned_poses_under_an_unidentified_referent():
    st = _structure()
    free = np.flatnonzero(st.free_pose)
    names = [perceptual_symbol_space().names[i] for i in free]
    assert {"pd:3dof", "pd:6dof"} <= set(names) and not any("|" in n for n in names)
    nothing = [("NP", np.array([], dtype=np.int64), np.array([], dtype=np.int64))]
    with_free, without = st.tokens(nothing, 0, True), st.tokens(nothing, 0, False)
    changed = np.flatnonzero((with_free != without).any(axis=1))
    assert np.array_equal(changed, free)
    blue = perceptual_symbol_space().index["cd:blue"]
    identified = [("NP", np.array([blue], dtype=np.int64), np.array([blue], dtype=np.int64))]
    assert np.array_equal(st.tokens(identified, 0, True), st.tokens(identified, 0, False))
