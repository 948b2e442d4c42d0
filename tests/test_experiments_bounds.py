"""The ratios' bounds (`lpmtool.experiments.bounds`): what the symbol spaces allow, on hand-built world models."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from lpmtool.experiments import bounds
from lpmtool.symbols import task_space
from lpmtool.world_model import PerceivedObject, WorldModel


def _complete(colors: list[str], timings: dict[str, float]) -> WorldModel:
    objects = [PerceivedObject(id=f"c{i + 1}", properties={"color": c, "geometry": "cuboid", "label": "cube",
                                                           "region": "left"}) for i, c in enumerate(colors)]
    return WorldModel(scene_id="s", objects=objects, configuration=["complete"], timings=timings,
                      candidates=len(objects))


def test_space_size_is_the_task_space():
    for n in (0, 1, 2, 7, 20):
        assert bounds.sg_space_size(n) == len(task_space([f"c{i}" for i in range(n)]))


def test_sg_bound_is_the_ratio_of_mean_space_sizes():
    pairs = [(2, 10), (4, 10)]
    want = 2 * bounds.sg_space_size(10) / (bounds.sg_space_size(2) + bounds.sg_space_size(4))
    assert bounds.sg_bound(pairs) == pytest.approx(want)
    assert math.isnan(bounds.sg_bound([]))


def test_units_run_as_the_execution_semantics_say():
    wm = _complete(["red", "blue", "red", "green"], {})
    # A|B: B on every candidate, A on B's positives (the two red ones); an independent symbol on every one
    # pd:6dof also needs label and geometry (its model choice) and reads points and the oriented box there
    assert bounds.unit_runs(["pd:6dof|cd:red"], wm) == {"color": 4, "pose6": 2, "label": 2, "geometry": 2,
                                                        "prep:points": 2, "prep:obb": 2}
    # points are prepared once per candidate whichever units read them (region on all four, geometry on one)
    assert bounds.unit_runs(["gd:cuboid|cd:blue", "rd:left"], wm) == {
        "color": 4, "geometry": 1, "region": 4, "prep:points": 4, "prep:extent": 4}
    # no unit twice on a candidate: both conditionals' positives are one set
    assert bounds.unit_runs(["pd:6dof|cd:red", "pd:6dof|cd:blue"], wm)["pose6"] == 3


def test_needed_share_costs_units_per_candidate_on_the_complete_run():
    t = {"total_s": 1.0, "segmentation_s": 0.2, "color_s": 0.1, "pose_s": 0.5, "unit_pose3_s": 0.1, "unit_pose6_s": 0.4}
    wm = _complete(["red", "blue", "red", "green"], t)
    # segmentation + colour on all four + half of pose6 (two of four candidates)
    assert bounds.needed_share(["pd:6dof|cd:red"], wm) == pytest.approx(0.2 + 0.1 + 0.2)
    # ... + half of the label and geometry pd:6dof chooses its model by, and of the points and boxes it reads
    t.update({"label_s": 0.04, "geometry_s": 0.02, "points_s": 0.08, "obb_s": 0.02, "total_s": 1.16})
    assert bounds.needed_share(["pd:6dof|cd:red"], wm) == pytest.approx((0.5 + 0.08) / 1.16)


@dataclass
class _P:
    scene: str
    configuration: list[str]
    t4_s: float


@dataclass
class _G:
    adaptive_objects: int
    complete_objects: int


def test_corpus_bounds_and_the_summary_section():
    t = {"total_s": 1.0, "segmentation_s": 0.25, "color_s": 0.25, "pose_s": 0.5}
    wm = _complete(["red", "blue"], t)
    b = bounds.corpus_bounds([_P("s", ["pd:6dof|cd:red"], 2.0)], [_G(1, 2)], {"s": wm},
                             {"sg_ratio": 1.5, "perception_ratio": 1.0})
    assert b.perception_bound == pytest.approx(1 / 0.75)
    assert b.perception_fraction == pytest.approx(0.75)
    assert b.sg_fraction == pytest.approx(1.5 / b.sg_bound)
    assert bounds.Bounds.from_dict(b.to_dict()) == b
    text = "\n".join(bounds.bounds_markdown(b))
    assert "| per-phrase SG T5/T3 | 1.50 |" in text and "fraction of the bound" in text


def test_eval_writes_the_bounds_section(tmp_path):
    from experiments_support import FakeToolkit

    from lpmtool.experiments import EvalResults, EvalSettings, run_eval, write_results

    tiny = EvalSettings(fractions=(0.5,), trials=2, folds=None, repeats=1)
    res = run_eval(FakeToolkit((4, 5)), tiny, jobs=1)
    assert res.bounds and res.bounds["sg_bound"] >= 1.0
    write_results(res, tmp_path)
    assert "## Ratios against their bounds" in (tmp_path / "summary.md").read_text()
    assert EvalResults.load(tmp_path).bounds == pytest.approx(res.bounds, nan_ok=True)
