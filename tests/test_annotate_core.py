"""The headless annotation session: edits, undo/redo, saving, validation, filters, locking, agreement."""

from __future__ import annotations

import json

import pytest
from annotate_support import latest, make_corpus, scenes

from lpmtool.annotate_core import check_symbol, compute_agreement, open_session
from lpmtool.annotate_core.agreement import corpus_node_maps
from lpmtool.errors import BadInput


@pytest.fixture
def corpus(tmp_path):
    return make_corpus(tmp_path)


def _open(corpus, name="alice", **kw):
    return open_session(corpus, name, scene_objects=scenes(corpus).scene_objects, **kw)


def test_edit_is_saved_at_once_and_reopens(corpus):
    s, _ = _open(corpus)
    s.toggle("fx01-01", "perceptual", "/0/2", "cd:blue")
    assert latest(corpus, "alice")[("fx01-01", "perceptual")]["nodes"]["/0/2"] == ["gd:cuboid|cd:blue", "cd:blue"]
    assert s.status.saved and s.status.records_written == 1
    s.log.release()
    s2, _ = _open(corpus)
    assert s2.symbols("fx01-01", "perceptual", "/0/2") == ("gd:cuboid|cd:blue", "cd:blue")
    assert s2.changed_from_gold("fx01-01") and not s2.changed_from_gold("fx01-02")
    s2.log.release()


def test_undo_redo_are_saved_edits(corpus):
    s, _ = _open(corpus)
    s.clear_node("fx01-03", "task", "/0/1")
    s.toggle("fx01-03", "task", "/0/1", "object:o5")
    assert s.symbols("fx01-03", "task", "/0/1") == ("object:o5",)
    s.undo()
    assert s.symbols("fx01-03", "task", "/0/1") == ()
    s.undo()
    assert s.symbols("fx01-03", "task", "/0/1") == ("object:o3",)  # back to the gold pre-annotation
    assert s.undo() is None
    s.redo()
    assert s.symbols("fx01-03", "task", "/0/1") == ()
    assert latest(corpus, "alice")[("fx01-03", "task")]["nodes"]["/0/1"] == []
    s.toggle("fx01-03", "task", "/0/1", "object:o4")
    assert s.redo() is None  # a new edit drops the redo stack
    s.log.release()


def test_review_progress_and_filters(corpus):
    s, _ = _open(corpus)
    assert s.progress() == (0, 6)
    s.mark_reviewed("fx01-02")
    assert s.progress() == (1, 6) and s.is_reviewed("fx01-02")
    assert 1 not in s.matching("unreviewed") and len(s.matching("unreviewed")) == 5
    assert s.matching("changed") == []
    s.accept_node("fx02-01", "task", "/0/2")  # same as gold: not a change
    assert s.matching("changed") == []
    s.clear_node("fx02-01", "task", "/0/2")
    assert s.matching("changed") == [3]
    assert s.next_unreviewed(0) == 2
    s.mark_reviewed("fx01-02")  # toggles back
    assert s.progress() == (0, 6)
    s.log.release()


def test_blank_mode_starts_empty_and_accepts_suggestions(corpus):
    s, _ = _open(corpus, blank=True)
    assert s.symbols("fx01-01", "perceptual", "/") == ()
    s.accept_instruction("fx01-01")
    assert set(s.symbols("fx01-01", "perceptual", "/")) == {"gd:cuboid|cd:blue", "pd:6dof|cd:blue"}
    assert s.symbols("fx01-01", "task", "/") == ("constraint:pick(o1)",)
    s.undo()
    assert s.symbols("fx01-01", "task", "/") == ()
    s.log.release()


@pytest.mark.parametrize(("space", "symbol", "why"), [
    ("perceptual", "cd:purple", "unknown perceptual symbol"),
    ("perceptual", "gd:sphere|rd:left", "outside the five families"),
    ("task", "object:o9", "not in the scene"),
    ("task", "constraint:place(o1,in,o9)", "not in the scene"),
    ("task", "cd:blue", "unknown task symbol"),
])
def test_symbols_outside_the_node_space_are_refused(corpus, space, symbol, why):
    s, _ = _open(corpus)
    with pytest.raises(BadInput, match=why):
        s.toggle("fx01-01", space, "/0/2", symbol)
    with pytest.raises(BadInput, match="no phrase"):
        s.toggle("fx01-01", "perceptual", "/0/9", "cd:blue")
    assert s.status.records_written == 0
    s.log.release()
    with pytest.raises(BadInput):
        check_symbol(space, symbol, {"o1", "o2"})


def test_bad_symbols_in_a_loaded_annotator_file_are_flagged(corpus):
    (corpus / "annotators").mkdir()
    rec = {"instruction": "fx01-01", "space": "task", "reviewed": False, "updated": "2026-01-01T00:00:00Z",
           "nodes": {"/": ["constraint:pick(o9)"], "/0": [], "/0/1": [], "/0/2": ["object:o1"]}}
    rec2 = dict(rec, space="perceptual", nodes={"/": ["pd:6dof|rd:left"], "/0": [], "/0/1": [], "/0/2": []})
    (corpus / "annotators" / "alice.jsonl").write_text(json.dumps(rec) + "\n" + json.dumps(rec2) + "\n")
    s, _ = _open(corpus)
    problems = s.problems("fx01-01")
    assert any("o9" in p and "not in the scene" in p for p in problems)
    assert any("outside the five families" in p for p in problems)
    assert s.problems("fx01-02") == []
    s.log.release()


def test_a_second_writer_is_refused(corpus):
    s, _ = _open(corpus)
    with pytest.raises(BadInput, match="open in another lpmtool annotate"):
        _open(corpus)
    s.log.release()
    s2, _ = _open(corpus)  # free again once the first one closed
    s2.log.release()


def test_disagreement_filter_and_agreement(corpus):
    a, _ = _open(corpus, "alice")
    a.toggle("fx01-01", "perceptual", "/0/2", "cd:blue")
    a.mark_reviewed("fx01-02")
    a.log.release()
    b, _ = _open(corpus, "bob")
    assert b.matching("disagree") == []  # bob has nothing yet: nothing to disagree on
    b.mark_reviewed("fx01-01")
    b.mark_reviewed("fx01-02")
    assert b.matching("disagree") == [0]
    b.log.release()

    maps = corpus_node_maps(corpus)
    result = compute_agreement(maps)
    assert result.coders == ["alice", "bob"]
    assert result.disagreeing_instructions() == {"fx01-01"}
    (d,) = result.disagreements
    assert (d.instruction, d.space, d.node, d.symbol, d.chosen_by, d.not_chosen_by) == (
        "fx01-01", "perceptual", "/0/2", "cd:blue", ("alice",), ("bob",))
    perceptual = next(f for f in result.spaces if f.space == "perceptual")
    # fx01-01 and fx01-02: 3 and 2 candidate symbols on 4 nodes each; one decision differs out of 20
    assert perceptual.items == 20
    assert perceptual.mean_kappa is not None and 0.7 < perceptual.mean_kappa < 1.0
    cd = next(f for f in result.families if f.family == "cd")
    assert cd.items == 4 and cd.positives == 1
    task = next(f for f in result.spaces if f.space == "task")
    assert task.alpha == pytest.approx(1.0) and task.mean_kappa == pytest.approx(1.0)


def test_agreement_against_hand_computed_kappa():
    maps = {"a": {("i", "perceptual"): {"/": ["cd:red", "cd:blue"], "/0": ["cd:red"]}},
            "b": {("i", "perceptual"): {"/": ["cd:red"], "/0": ["cd:red", "cd:blue"]}}}
    result = compute_agreement(maps)
    (fam,) = result.families
    # items: 2 nodes x {cd:blue, cd:red}; a = 1,1,0,1 b = 1,0,1,1: Ao = .5, Ae = .75^2 + .25^2 = .625
    assert fam.items == 4
    assert fam.kappa[("a", "b")] == pytest.approx((0.5 - 0.625) / (1 - 0.625))
    assert len(result.disagreements) == 2


class _FakeLPM:
    """Stands in for a trained LanguagePerceptionModel: confident on cubes, unsure elsewhere."""

    def infer(self, phrases):
        from types import SimpleNamespace

        nodes = {a: [] for a in phrases.addresses()}
        if "cube" in phrases.text:
            nodes["/"] = ["cd:blue", "pd:6dof|cd:blue"]
            return SimpleNamespace(nodes=nodes, score=-0.1)
        return SimpleNamespace(nodes=nodes, score=-5.0 * len(nodes))


def test_model_suggestions_and_low_confidence_filter(corpus):
    from lpmtool.annotate_core.session import GoldSuggester
    from lpmtool.annotate_core.suggest import ModelSuggester, default_suggesters

    s, _ = _open(corpus, suggesters=[GoldSuggester(), ModelSuggester(_FakeLPM())])
    assert s.has_confidence()
    assert s.matching("lowconf") == [1, 2, 3, 4]  # every instruction without "cube"
    s.accept_node("fx01-01", "perceptual", "/", source=1)
    assert s.symbols("fx01-01", "perceptual", "/") == ("cd:blue", "pd:6dof|cd:blue")
    with pytest.raises(BadInput, match="no lpm model suggestion"):
        s.accept_node("fx01-01", "task", "/", source=1)  # the LPM suggests Γ^P only
    s.log.release()
    assert [x.name for x in default_suggesters(corpus)] == ["rules"]  # no lpm.npz there


def test_a_torn_last_line_and_bad_lines_anywhere_are_moved_aside_with_a_notice(corpus):
    s, _ = _open(corpus)
    s.clear_node("fx01-01", "task", "/0/2")
    s.log.release()
    path = corpus / "annotators" / "alice.jsonl"
    side = corpus / "annotators" / "alice.jsonl.rejected"
    with open(path, "a") as fh:
        fh.write('{"instruction": "fx01-02", "space": "ta')  # a crash in the middle of a write
    s, opened = _open(corpus)
    assert opened.repaired and "truncated" in opened.repaired and "alice.jsonl.rejected" in opened.repaired
    assert s.symbols("fx01-01", "task", "/0/2") == ()
    s.toggle("fx01-01", "task", "/0/2", "object:o1")  # appended after a whole line, not onto the fragment
    s.log.release()
    assert side.read_text() == '{"instruction": "fx01-02", "space": "ta\n'
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0], "not json", '{"instruction": 3}', lines[1]]) + "\n")
    s, opened = _open(corpus)  # a bad line in the middle no longer blocks the corpus
    assert "lines 2 (bad JSON" in opened.repaired and "3 (" in opened.repaired
    assert s.symbols("fx01-01", "task", "/0/2") == ("object:o1",)
    s.log.release()
    assert side.read_text().splitlines()[1:] == ["not json", '{"instruction": 3}']
    assert len(path.read_text().splitlines()) == 2 and oct(path.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask() -> int:
    from lpmtool.atomic import current_umask

    return current_umask()
