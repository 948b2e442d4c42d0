"""Each experiment on a tiny fake corpus (tests/experiments_support.py), the tables' columns, the outputs."""

from __future__ import annotations

import json
import math
import os

import pandas as pd
import pytest
from experiments_support import FakeLPMFactory, FakeToolkit

from lpmtool.atomic import atomic_write_text
from lpmtool.errors import BadInput
from lpmtool.experiments import EvalResults, EvalSettings, run_eval, write_results
from lpmtool.experiments import exp1_lpm_accuracy as exp1
from lpmtool.experiments import exp2_perception as exp2
from lpmtool.experiments import exp3_grounding as exp3
from lpmtool.experiments.parallel import Executor

TINY = EvalSettings(fractions=(0.2, 0.5, 0.9), trials=3, folds=None, repeats=2, scaling_sizes=(4, 8),
                    scaling_instructions=2, scaling_repeats=1)


@pytest.fixture(scope="module")
def toolkit():
    return FakeToolkit((4, 5, 6))


@pytest.fixture(scope="module")
def results(toolkit):
    return run_eval(toolkit, TINY, jobs=1, with_scaling=True)


def test_fraction_grid_is_the_papers():
    assert exp1.fraction_grid() == [0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
    assert exp1.fraction_grid() == list(exp1.PAPER_FRACTIONS)


def test_splits_are_fresh_per_trial_disjoint_and_seeded():
    splits = exp1.make_splits(20, [0.2, 0.9], 4, seed=3)
    assert len(splits) == 8
    for s in splits:
        assert not set(s.train) & set(s.test) and len(s.train) + len(s.test) == 20
        assert len(s.train) == (4 if s.fraction == 0.2 else 18)
    assert len({s.train for s in splits if s.fraction == 0.2}) == 4  # a new sample every trial
    assert splits == exp1.make_splits(20, [0.2, 0.9], 4, seed=3)
    assert splits != exp1.make_splits(20, [0.2, 0.9], 4, seed=4)


def test_exp1_sweep_is_deterministic_and_parallel_gives_the_same(toolkit):
    inst = toolkit.instructions()
    seq = exp1.run_fraction_sweep(inst, FakeLPMFactory(), fractions=(0.3, 0.8), trials=3, seed=1)
    with Executor(2) as ex:
        par = exp1.run_fraction_sweep(inst, FakeLPMFactory(), fractions=(0.3, 0.8), trials=3, seed=1, executor=ex)
    assert [vars(t) for t in seq] == [vars(t) for t in par]
    table = exp1.accuracy_table(seq)
    assert list(table.columns) == ["fraction", "label", "trials", "n_train", "accuracy", "accuracy_ci"]
    low, high = table["accuracy"]
    assert high > low  # the fake LPM learns words: more training data, better accuracy


def test_leave_one_out_holds_out_each_instruction(toolkit):
    inst = toolkit.instructions()
    loo = exp1.run_leave_one_out(inst, FakeLPMFactory())
    assert [r.instruction for r in loo] == [i.id for i in inst]
    assert all(r.model is not None for r in loo)
    # a word seen only in the held-out instruction cannot be known by its model
    assert len({id(r.model) for r in loo}) == len(inst)
    folds = exp1.held_out_folds(len(inst), 4, seed=0)
    assert sorted(i for f in folds for i in f) == list(range(len(inst))) and len(folds) == 4


def test_root_match_is_exact_set_equality():
    assert exp1.root_match(["cd:red", "gd:sphere"], ["gd:sphere", "cd:red"])
    assert not exp1.root_match(["cd:red"], ["cd:red", "gd:sphere"])


def test_exp2_records_per_instruction(results, toolkit):
    recs = results.perception
    assert len(recs) == len(toolkit.instructions())
    assert {r.complexity for r in recs} == {4, 5, 6}
    for r in recs:
        assert r.t1_s > 0 and r.t2_s > 0 and r.t4_s > 0
        assert r.complete_objects == r.complexity
        assert r.adaptive_objects <= r.complete_objects


def test_exp2_requires_held_out_models(toolkit):
    inst = toolkit.instructions()
    bare = [exp1.LooResult(i.id, list(i.root_perceptual), list(i.root_perceptual)) for i in inst]
    with pytest.raises(ValueError, match="held-out model"):
        exp2.run_perception(inst, bare, toolkit, repeats=1)


def test_exp3_maps_ids_and_scores_against_gold(results):
    recs = results.grounding
    assert recs and all(r.gold and r.gold[0].startswith("constraint:pick(o") for r in recs)
    assert all(r.t3_phrase_s > 0 and r.t5_phrase_s > 0 for r in recs)
    assert sum(r.complete_correct for r in recs) >= len(recs) - 1  # fake SG + complete Υ: ~always right
    # accuracy is on TRUE ids: the fake pipeline numbers candidates in reverse, so a raw id would be wrong
    assert all(c.startswith("constraint:pick(o") for r in recs for c in r.complete_constraints)


def test_rename_objects_and_inversion():
    m = {"o3": "c1", "o1": "c2"}
    assert exp3.rename_objects("constraint:place(o3,on,o1)", m) == "constraint:place(c1,on,c2)"
    assert exp3.rename_objects("object:o3", m) == "object:c1"
    assert exp3.rename_objects("color:red", m) == "color:red"
    assert exp3.rename_objects("constraint:pick(o9)", m) is None
    assert exp3.rename_objects("constraint:pick(o9)", m, missing="?") == "constraint:pick(?)"
    assert exp3.invert({"c2": "o1", "c10": "o1", "c1": "o3"}) == {"o1": "c2", "o3": "c1"}
    assert exp3.to_world_model_ids({"/": ["constraint:pick(o9)"]}, m) is None


def test_sg_is_trained_leave_one_scene_out(toolkit):
    inst = toolkit.instructions()
    examples = {i.id: [(i.scene,)] for i in inst}
    models = exp3.train_scene_models(inst, examples, _FitRecorderFactory())
    for scene, model in models.items():
        assert scene not in model.seen and model.seen == set(toolkit.scenes()) - {scene}


class _FitRecorder:
    def fit(self, ex):
        self.seen = {e[0] for e in ex}


class _FitRecorderFactory:
    def __call__(self, seed):
        return _FitRecorder()


def test_tables_have_ours_beside_the_papers(results):
    t1, t2, t3 = results.table1(), results.table2(), results.table3()
    for cols in (["T4_s", "T4_s_ci", "T1T2_s", "T1T2_s_ci", "paper_T4_s", "paper_T4_s_ci", "paper_T1T2_s",
                  "paper_T1T2_s_ci"],):
        assert set(cols) <= set(t1.columns)
    assert {"T5_ms", "T3_ms", "paper_T5_ms", "paper_T3_ms_ci"} <= set(t2.columns)
    assert list(t1["world_complexity"]) == ["4", "5", "6", "15", "16", "17", "18", "20", "mean"]
    paper_row = t1.set_index("world_complexity").loc["15"]
    assert (paper_row["paper_T4_s"], paper_row["paper_T1T2_s_ci"]) == (4.40, 0.07)
    assert math.isnan(paper_row["T4_s"])
    assert list(t3["type"]) == ["adaptive", "complete", "ratio"]
    ratio_row = t3.set_index("type").loc["ratio"]
    assert ratio_row["paper_T_P_s"] == 4.19 and ratio_row["paper_T_SG_ms"] == 9.30
    assert ratio_row["T_P_s"] == pytest.approx(t3.loc[1, "T_P_s"] / t3.loc[0, "T_P_s"])


def test_write_results_files_and_round_trip(results, tmp_path):
    write_results(results, tmp_path)
    names = {p.name for p in tmp_path.iterdir()}
    assert {"table1.csv", "table1.md", "table2.csv", "table2.md", "table3.csv", "table3.md", "exp1_accuracy.csv",
            "figure4.png", "summary.md", "results.json", "scaling.csv", "scaling.png"} <= names
    assert not [n for n in names if n.endswith(".tmp")]
    assert (tmp_path / "figure4.png").read_bytes()[:4] == b"\x89PNG"
    t1 = pd.read_csv(tmp_path / "table1.csv")
    assert "paper_T4_s" in t1.columns and "T1T2_s" in t1.columns
    md = (tmp_path / "table3.md").read_text()
    assert "paper" in md and "4.19" in md and "±" in md
    summary = (tmp_path / "summary.md").read_text()
    assert "CPU:" in summary and "Wall time" in summary and "T4/(T1+T2)" in summary
    again = EvalResults.load(tmp_path)
    pd.testing.assert_frame_equal(again.table3(), results.table3())
    assert json.loads((tmp_path / "results.json").read_text())["headline"]["lpm_loo_accuracy"] == pytest.approx(
        results.headline()["lpm_loo_accuracy"])
    scaling = pd.read_csv(tmp_path / "scaling.csv")
    assert list(scaling["objects"]) == [4, 8]


def test_atomic_write_keeps_the_old_file_when_interrupted(tmp_path, monkeypatch):
    target = tmp_path / "table1.md"
    atomic_write_text(target, "old table\n")

    def interrupted(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        atomic_write_text(target, "new half")
    assert target.read_text() == "old table\n"
    assert [p.name for p in tmp_path.iterdir()] == ["table1.md"]


def test_bad_corpus_is_reported_before_any_work():
    tk = FakeToolkit((4,))
    tk._instructions = tk._instructions[:2]
    with pytest.raises(BadInput, match="at least"):
        run_eval(tk, TINY)
    tk = FakeToolkit((4, 5))
    tk.worlds.pop("scene02")
    with pytest.raises(BadInput, match="scene02"):
        run_eval(tk, TINY)
    assert tk.perceive_calls == 0


def test_scene_folds_and_quick_subsets(toolkit):
    assert exp3.scene_folds(["b", "a", "c"], None) == [["a"], ["b"], ["c"]]
    assert exp3.scene_folds(["a", "b", "c", "d"], 2) == [["a", "b"], ["c", "d"]]
    quick = EvalSettings.quick_run()
    res = run_eval(toolkit, EvalSettings(fractions=(0.5,), trials=2, folds=3, repeats=1, sg_folds=2,
                                         timed_per_scene=2))
    assert len(res.perception) == 2 * len(toolkit.scenes()) == len(res.grounding)
    assert quick.quick and quick.sg_label == "2 folds of scenes" and quick.held_out_label == "5-fold CV"


def test_scaling_on_grounded_generated_worlds_scores_accuracy():
    from experiments_support import FakeGroundedToolkit

    from lpmtool.experiments import scaling

    tk = FakeGroundedToolkit((4, 5))
    lpm = FakeLPMFactory()(0).fit(tk.instructions())
    examples, _ = exp3.training_examples(tk.instructions(), tk, {s: tk.perceive(tk.observation(s), "complete")
                                                                 for s in tk.scenes()},
                                         {s: tk.ground_truth(s) for s in tk.scenes()})
    from experiments_support import FakeSGFactory

    sg = FakeSGFactory()(0).fit([e for v in examples.values() for e in v])
    recs = scaling.run_scaling(tk, tk.instructions(), lpm, sg, sizes=(4, 6), per_world=2, repeats=1)
    table = scaling.scaling_table(recs)
    assert list(table["objects"]) == [4, 6] and list(table["complete_objects"]) == [4.0, 6.0]
    assert table["sg_accuracy_complete"].notna().all()


def test_progress_in_a_log_file_prints_one_line_per_task():
    import io

    from rich.console import Console

    from lpmtool.experiments.progress import RichReporter

    buf = io.StringIO()
    with RichReporter(Console(file=buf)) as reporter:
        with reporter.task("exp 1: sweep", 4) as advance:
            advance(4)
    assert buf.getvalue().startswith("exp 1: sweep: 4 done in ")


def test_the_parallel_workers_stop_with_their_executor():
    import psutil

    from lpmtool.experiments.parallel import Executor

    def workers() -> list[psutil.Process]:  # (loky's resource trackers, a few MB each, may stay)
        out = []
        for p in psutil.Process().children(recursive=True):
            try:
                if p.status() != psutil.STATUS_ZOMBIE and "resource_tracker" not in " ".join(p.cmdline()):
                    out.append(p)
            except psutil.NoSuchProcess:
                continue
        return out

    with Executor(2) as executor:
        assert executor.map(abs, [(-1,), (-2,), (3,)]) == [1, 2, 3]
        assert workers()  # alive while the executor is
    assert not workers()
