"""Table 4 of `lpmtool eval` (task success, adaptive vs complete) on the fake corpus with a fake arm: the rates,
the failures by kind, the files, the summary, the results.json round trip, and the classification itself."""

from __future__ import annotations

import json

import pytest
from experiments_support import FakeToolkit

from lpmtool.experiments import EvalResults, EvalSettings, run_eval, write_results
from lpmtool.experiments import exp4_task_success as exp4


class ArmToolkit(FakeToolkit):
    """The fake corpus, with a fake `execute`: red objects are dropped (grasp), the gear is grounded to the wrong
    object under adaptive perception (grounding), everything else succeeds. World-model ids are 'w' + true id."""

    def task_runner(self):
        gold = {(i.scene, i.text): i for i in self.instructions()}

        def run(scene: str, text: str, complete: bool) -> dict:
            ins = gold[(scene, text)]
            true = exp4.gold_constraints(ins)[0][len("constraint:pick("):-1]
            referent = "o1" if ("gear" in text and not complete and true != "o1") else true
            checks = [{"check": f"constraint:pick(w{referent})", "ok": "red" not in text, "kind": "grasp",
                       "reason": "grasp failed: the suction cup found nothing" if "red" in text else "lifted"}]
            return {"status": "grounded", "constraints": [f"constraint:pick(w{referent})"],
                    "true_ids": {f"w{o.id}": o.id for o in self.worlds[scene]}, "checks": checks,
                    "timings": {"grounding_s": 0.01, "planning_s": 0.001, "simulation_s": 0.02}}

        return run


SETTINGS = EvalSettings.quick_run()


@pytest.fixture(scope="module")
def results():
    return run_eval(ArmToolkit((4, 5)), SETTINGS, jobs=1, with_execution=True)


def expected(toolkit: ArmToolkit, mode: str) -> tuple[int, int, int]:
    """(successes, grasp failures, grounding failures) the fake arm must produce on the timed instructions."""
    timed = [i for i in toolkit.instructions() if int(i.id.split("-")[1]) <= SETTINGS.timed_per_scene]
    red = sum("red" in i.text for i in timed)
    wrong = [i for i in timed if "gear" in i.text and mode == "adaptive"
             and exp4.gold_constraints(i) != ["constraint:pick(o1)"] and "red" not in i.text]
    wrong_red = [i for i in timed if "gear" in i.text and mode == "adaptive"
                 and exp4.gold_constraints(i) != ["constraint:pick(o1)"] and "red" in i.text]
    return len(timed) - red - len(wrong), red - len(wrong_red), len(wrong) + len(wrong_red)


def test_table4_counts_success_and_failures_by_kind(results):
    t4 = results.table4().set_index("mode")
    toolkit = ArmToolkit((4, 5))
    for mode in ("adaptive", "complete"):
        ok, grasp, grounding = expected(toolkit, mode)
        n = int(t4.loc[mode, "instructions"])
        assert n == 8  # 4 timed instructions per scene, 2 scenes
        assert t4.loc[mode, "success_rate"] == pytest.approx(ok / n)
        assert t4.loc[mode, "failures_grasp"] == grasp and t4.loc[mode, "failures_grounding"] == grounding
        assert t4.loc[mode, "failures_perception"] == 0 and t4.loc[mode, "failures_place"] == 0
    assert t4.loc["adaptive", "success_rate"] < t4.loc["complete", "success_rate"]
    assert all(r.kind in exp4.KINDS for r in results.execution if not r.success)
    assert all(r.reason for r in results.execution if not r.success)


def test_table4_is_written_summarised_and_survives_results_json(results, tmp_path):
    write_results(results, tmp_path)
    md = (tmp_path / "table4.md").read_text()
    assert "Table 4" in md and "fail: grasp" in md and "**grasp**: " in md and "**grounding**: " in md
    summary = (tmp_path / "summary.md").read_text()
    assert "task success, adaptive (Table 4)" in summary and "## Table 4" in summary
    loaded = EvalResults.load(tmp_path)
    assert [r.to_dict() for r in loaded.execution] == [r.to_dict() for r in results.execution]
    assert loaded.headline()["task_success_adaptive"] == results.headline()["task_success_adaptive"]
    data = json.loads((tmp_path / "results.json").read_text())
    assert len(data["exp4"]) == 16


def test_no_table4_without_execution_or_an_arm(tmp_path):
    plain = run_eval(FakeToolkit((4, 4)), SETTINGS, jobs=1, with_execution=True)
    assert not plain.execution and any("Table 4 not run" in n for n in plain.notes)
    assert "task_success_adaptive" not in plain.headline()
    write_results(plain, tmp_path)
    assert not (tmp_path / "table4.md").exists()
    assert not run_eval(ArmToolkit((4, 4)), SETTINGS, jobs=1).execution  # off unless asked


def test_classify_names_the_kind():
    gold = ["constraint:place(o1,near,o2)"]
    ids = {"c1": "o1", "c2": "o2", "c3": "o3"}
    ok = {"status": "grounded", "constraints": ["constraint:place(c1,near,c2)"], "true_ids": ids,
          "checks": [{"check": "place", "ok": True, "kind": "place", "reason": ""}]}
    assert exp4.classify(ok, gold) == (True, None, "")
    moved = {**ok, "checks": [{"check": "others still", "ok": False, "kind": "place", "reason": "moved: o3 4 cm"}]}
    assert exp4.classify(moved, gold)[1] == "place"
    wrong = {**ok, "constraints": ["constraint:place(c1,near,c3)"]}
    assert exp4.classify(wrong, gold)[1] == "grounding"
    nothing = {**ok, "status": "nothing", "constraints": [],
               "checks": [{"check": "grounding", "ok": False, "kind": "grounding", "reason": "no blue cube"}]}
    assert exp4.classify(nothing, gold)[:2] == (False, "grounding")
    unseen = {**ok, "true_ids": {"c1": "o1"}, "constraints": []}
    assert exp4.classify(unseen, gold)[1] == "perception"
    assert exp4.to_true("constraint:place(c1,in,c9)", ids) == "constraint:place(o1,in,?)"
