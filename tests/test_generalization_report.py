"""The generalization benchmark's perfect-perception diagnostic and its report."""

from __future__ import annotations

import pytest

from lpmtool.experiments.generalization import GeneralizationResults, Outcome, truth_world_model
from lpmtool.world import get_ground_truth


def test_the_truth_world_model_holds_every_true_object_with_its_true_properties():
    truth = get_ground_truth("scene01")
    wm = truth_world_model("scene01")
    assert [o.id for o in wm.objects] == [o.id for o in truth.objects]
    for o, t in zip(wm.objects, truth.objects, strict=True):
        assert (o.get("color"), o.get("geometry"), o.get("region")) == (t.color, t.geometry, t.region)
        assert o.get("label") == (t.label or t.kind)  # the full space: kinds are labels
        assert o.size == pytest.approx(t.volume, rel=1e-6)  # what "biggest" compares


def test_the_report_adds_the_perfect_perception_column_and_the_held_out_row():
    res = GeneralizationResults(held_out=("bare_box",))
    for mode, right in (("adaptive", False), ("complete", True), ("truth", True)):
        res.outcomes.append(Outcome("i1", "pick up the box", "bare_box", mode, "grounded", "grounded", right))
        res.outcomes.append(Outcome("i2", "pick up the cup", "seen:simple", mode, "grounded", "grounded", True))
    text = res.markdown()
    assert "perfect perception" in text.splitlines()[0]
    held = next(line for line in text.splitlines() if line.startswith("| **held-out types**"))
    assert held == "| **held-out types** | yes | 1 | 0.0% | 100.0% | 100.0% |"
    assert res.table()[0]["truth"] == 1.0


def test_the_report_adds_the_clutter_piles_below_the_tidy_scenes():
    res = GeneralizationResults(held_out=("bare_box",))
    res.piles = GeneralizationResults(held_out=("bare_box",))
    for mode, right in (("adaptive", True), ("complete", False)):
        res.outcomes.append(Outcome("bench0001-1", "pick up the cup", "seen:simple", mode, "grounded", "grounded",
                                    True))
        res.piles.outcomes.append(Outcome("pile90000-3", "pick up the cup", "seen:simple", mode, "grounded",
                                          "grounded", right))
    text = res.markdown()
    assert "On the clutter benchmark piles (1 piles" in text
    assert text.splitlines()[-2] == "| **all** | | 1 | 100.0% | 0.0% |"
    assert res.to_dict()["piles"]["table"][0]["complete"] == 0.0
