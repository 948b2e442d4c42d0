"""The ratios' bounds (`lpmtool.experiments.bounds`): what the symbol spaces allow, on hand-built world models."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from lpmtool.experiments import bounds
from lpmtool.symbols import task_space
from lpmtool.world_model import PerceivedObject, WorldModel


def _complete(colors: list[str], timings: dict[str, float]) -> WorldModel:
    # (labels that name no catalogue kind: pd:6dof's model is chosen by the geometry too)
    objects = [PerceivedObject(id=f"c{i + 1}", properties={"color": c, "geometry": "cuboid", "label": "other",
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
    # points are prepared once per candidate whichever units read them (region on all four, geometry on one, with
    # the label it takes a recognised kind's geometry class from)
    assert bounds.unit_runs(["gd:cuboid|cd:blue", "rd:left"], wm) == {
        "color": 4, "geometry": 1, "label": 1, "region": 4, "prep:points": 4, "prep:extent": 4}
    # no unit twice on a candidate: both conditionals' positives are one set
    assert bounds.unit_runs(["pd:6dof|cd:red", "pd:6dof|cd:blue"], wm)["pose6"] == 3
    # demand-driven pose: pd:3dof on the red ones, then registration (and its model's label and geometry) on
    # the one red object the constraints named
    assert bounds.unit_runs(["pd:6dof|cd:red"], wm, posed=["c1"]) == {
        "color": 4, "pose3": 2, "pose6": 1, "label": 1, "geometry": 1, "prep:points": 2, "prep:extent": 2,
        "prep:obb": 1}
    assert "pose6" not in bounds.unit_runs(["pd:6dof|cd:red"], wm, posed=[])  # nothing named: no registration
    # a label that names a kind chooses the model alone: no geometry for it (`pose.model_kinds`)
    wm.objects[0].properties["label"] = "chips_can"
    assert bounds.unit_runs(["pd:6dof|cd:red"], wm)["geometry"] == 1


def test_the_label_shape_check_runs_where_the_label_value_matters():
    wm = _complete(["red", "blue", "red", "green"], {})
    for o in wm.objects:  # the network sure of a cube: the shape check (`pipeline.SHAPE_UNIT`) would look again
        o.properties["label"], o.properties["label_scores"] = "cube", {"cube": 0.97, "gear": 0.03}
    wm.objects[3].properties["label"] = "chips_can"  # a YCB label: no shape check
    # a query for a YCB label on every candidate keeps none of them here: no check
    assert "shape" not in bounds.unit_runs(["ld:chips_can"], wm)
    # ... and checks the ones the world model keeps with their label (the red ones, kept by cd:red)
    assert bounds.unit_runs(["pd:3dof|ld:chips_can", "cd:red"], wm)["shape"] == 2
    # a query for a shape checks every shape label it reads (three cubes; the can is not checked)
    assert bounds.unit_runs(["ld:gear"], wm)["shape"] == 3
    assert bounds.unit_runs(["ld:gear|cd:red"], wm)["shape"] == 2
    # an unsure label is settled by its fits in the label unit itself
    wm.objects[0].properties["label_scores"] = {"cube": 0.6, "gear": 0.4}
    assert bounds.unit_runs(["ld:gear|cd:red"], wm)["shape"] == 1


def test_needed_share_costs_units_per_candidate_on_the_complete_run():
    t = {"total_s": 1.0, "segmentation_s": 0.2, "color_s": 0.1, "pose_s": 0.5, "unit_pose3_s": 0.1, "unit_pose6_s": 0.4}
    wm = _complete(["red", "blue", "red", "green"], t)
    # segmentation + colour on all four + half of pose6 (two of four candidates)
    assert bounds.needed_share(["pd:6dof|cd:red"], wm) == pytest.approx(0.2 + 0.1 + 0.2)
    # ... + half of the label and geometry pd:6dof chooses its model by, and of the points and boxes it reads
    t.update({"label_s": 0.04, "geometry_s": 0.02, "points_s": 0.08, "obb_s": 0.02, "total_s": 1.16})
    assert bounds.needed_share(["pd:6dof|cd:red"], wm) == pytest.approx((0.5 + 0.08) / 1.16)


def test_fit_cost_recovers_fixed_and_per_item_costs_and_ignores_a_stall():
    samples = [(n, 0.004 + 0.001 * n) for n in (1, 2, 3, 4, 10, 20)]
    c = bounds.fit_cost(samples)
    assert (c.fixed_s, c.per_item_s, c.samples) == (pytest.approx(0.004), pytest.approx(0.001), 6)
    assert c(5) == pytest.approx(0.009) and c(5, fixed=False) == pytest.approx(0.005)
    stalled = bounds.fit_cost([*samples, (2, 0.5)])  # one call preempted for half a second
    assert (stalled.fixed_s, stalled.per_item_s) == (pytest.approx(0.004), pytest.approx(0.001))
    # per place too (the SG per phrase); never a negative cost
    sg = bounds.fit_cost([(n, 3 * n * (n - 1), 2e-4 + 1e-5 * n + 2e-7 * 3 * n * (n - 1)) for n in (1, 2, 4, 9, 15)],
                         places=True)
    assert (sg.fixed_s, sg.per_item_s, sg.per_place_s) == (pytest.approx(2e-4), pytest.approx(1e-5),
                                                            pytest.approx(2e-7))
    assert bounds.fit_cost([(1, 0.002), (10, 0.001)]).per_item_s == 0.0
    assert math.isnan(bounds.fit_cost([]).fixed_s)


def test_adaptive_cost_pays_one_fixed_cost_per_unit_it_needs():
    wm = _complete(["red", "blue", "red", "green"], {})
    costs = {u: bounds.Cost(0.01, 0.001) for u in ("color", "pose6", "label", "geometry", "prep:points", "prep:obb")}
    # colour on 4, then pose6, label, geometry, points, oriented box on the two red ones: 6 calls
    assert bounds.adaptive_cost(["pd:6dof|cd:red"], wm, costs) == pytest.approx(6 * 0.01 + 0.001 * (4 + 5 * 2))
    assert bounds.adaptive_cost(["pd:6dof|cd:red"], wm, costs, fixed=False) == pytest.approx(0.001 * 14)
    # no red object: pose6 and what it needs run on nobody, so they cost nothing
    assert bounds.adaptive_cost(["pd:6dof|cd:white"], wm, costs) == pytest.approx(0.01 + 0.004)


@dataclass
class _P:
    scene: str
    configuration: list[str]
    t1_s: float
    t2_s: float
    t4_s: float
    t2_segmentation_s: float = 0.25
    t4_segmentation_s: float = 0.25


@dataclass
class _G:
    adaptive_objects: int
    complete_objects: int
    t3_phrase_s: float = 0.0
    t5_phrase_s: float = 0.0


def _sg_cost(n: int) -> float:
    return 1e-4 + 2e-5 * n + 1e-7 * 3 * n * (n - 1)


def test_corpus_bounds_from_the_run_s_fitted_costs():
    wm = _complete(["red", "blue"], {"total_s": 1.0, "segmentation_s": 0.25})
    # the batches the run logged: colour costs 10 ms + 5 ms per candidate, pose6 20 ms + 100 ms per candidate
    wm.unit_calls = [("color", 2, 0.02), ("pose6", 2, 0.22)]
    adaptive = [WorldModel("s", [], [], unit_calls=[("color", 2, 0.02), ("pose6", 1, 0.12)]),
                WorldModel("t", [], [], unit_calls=[("color", 4, 0.03)])]
    grounding = [_G(1, 2, _sg_cost(1), _sg_cost(2)), _G(2, 2, _sg_cost(2), _sg_cost(2)),
                 _G(3, 9, _sg_cost(3), _sg_cost(9))]
    b = bounds.corpus_bounds([_P("s", ["pd:6dof|cd:red"], 0.01, 0.5, 2.0)], grounding, {"s": wm},
                             {"sg_ratio": 1.5, "perception_ratio": 2.0 / 0.51}, adaptive)
    # segmentation 0.25 + colour on both (0.02) + pose6 on the red one (0.12); with T1 = 0
    assert b.perception_bound == pytest.approx(2.0 / (0.25 + 0.02 + 0.12))
    assert b.perception_ceiling == pytest.approx(2.0 / (0.25 + 0.01 + 0.1))
    assert b.perception_fraction == pytest.approx(2.0 / 0.51 / b.perception_bound)
    # segmentation left out of both sides
    assert b.perception_ex_seg_measured == pytest.approx(1.75 / 0.26)
    assert b.perception_ex_seg_bound == pytest.approx(1.75 / 0.14)
    assert b.costs["pose6"]["fixed_s"] == pytest.approx(0.02) and b.costs["pose6"]["per_item_s"] == pytest.approx(0.1)
    # the SG's per-phrase cost, fitted from its T3 and T5 samples
    want = sum(_sg_cost(g.complete_objects) for g in grounding) / sum(_sg_cost(g.adaptive_objects) for g in grounding)
    assert b.sg_bound == pytest.approx(want, rel=1e-4)
    want0 = (sum(_sg_cost(g.complete_objects) - 1e-4 for g in grounding)
             / sum(_sg_cost(g.adaptive_objects) - 1e-4 for g in grounding))
    assert b.sg_ceiling == pytest.approx(want0, rel=1e-3)
    assert b.sg_symbol_bound == pytest.approx(bounds.sg_bound([(1, 2), (2, 2), (3, 9)]))
    assert b.sg_fraction == pytest.approx(1.5 / b.sg_bound)
    assert bounds.Bounds.from_dict(b.to_dict()) == b
    assert math.isnan(bounds.Bounds.from_dict({k: 1.0 for k in ("sg_bound", "sg_measured", "perception_bound",
                                                                 "perception_measured", "instructions")}).sg_ceiling)
    text = "\n".join(bounds.bounds_markdown(b))
    assert "| per-phrase SG T5/T3 | 1.50 |" in text and "fraction of the bound" in text
    assert "perception without segmentation (the work both share" in text and "| pose6 | 20.000 | 100.000 |" in text


def test_eval_writes_the_bounds_section(tmp_path):
    from experiments_support import FakeToolkit

    from lpmtool.experiments import EvalResults, EvalSettings, run_eval, write_results

    tiny = EvalSettings(fractions=(0.5,), trials=2, folds=None, repeats=1)
    res = run_eval(FakeToolkit((4, 5)), tiny, jobs=1)
    assert res.bounds and res.bounds["sg_bound"] >= 1.0
    write_results(res, tmp_path)
    assert "## Ratios against their bounds" in (tmp_path / "summary.md").read_text()
    loaded = EvalResults.load(tmp_path).bounds
    assert res.bounds["costs"]["sg"]["samples"] == 2 * len(res.grounding)  # (the fake perception logs no batch)
    for unit, cost in res.bounds.pop("costs").items():
        assert loaded["costs"][unit] == pytest.approx(cost, nan_ok=True)
    assert {k: v for k, v in loaded.items() if k != "costs"} == pytest.approx(res.bounds, nan_ok=True)


@dataclass
class _PosedP(_P):
    posed: list[str] | None = None


@dataclass
class _PosedG(_G):
    pose_calls: list[tuple[str, int, float]] | None = None


def _synthetic_run(seed: int, noise: float):
    """A run whose batches follow a known cost law, with multiplicative noise within ±`noise`: complete runs of
    8–20 candidates (one batch per unit), adaptive runs that colour every candidate and, after grounding,
    register one or two of them. Registration costs more per candidate in large batches (lockstep iterations
    run until the slowest candidate converges), so no line prices every batch exactly: the model's error is
    what the bound's guarantee is stated in."""
    rng = np.random.default_rng(seed)

    def law(unit: str, n: int) -> float:
        base = {"color": 5e-4 + 1e-4 * n,
                "pose6": 2e-3 + 3e-3 * n + (4e-3 * (n - 6) if n > 6 else 0.0),
                "label": 1e-3 + 4e-4 * n, "geometry": 1.5e-3 + 4e-4 * n,
                "prep:points": 1e-4 + 1e-4 * n, "prep:obb": 2e-4 + 2e-4 * n}[unit]
        return base * (1 + rng.uniform(-noise, noise))

    complete, adaptive, perception, grounding = {}, [], [], []
    for k in range(6):
        n = int(rng.integers(8, 21))
        scene = f"s{k}"
        wm = _complete([("red" if i < 2 else "blue") for i in range(n)], {})
        wm.scene_id = scene
        wm.unit_calls = [(u, n, law(u, n)) for u in ("color", "label", "geometry", "prep:points", "prep:obb",
                                                      "pose6")]
        seg = 0.02
        t4 = seg + sum(s for _, _, s in wm.unit_calls) + 0.002  # (and the pipeline's own bookkeeping)
        complete[scene] = wm
        for posed in (["c1"], ["c1", "c2"]):
            calls = [("color", n, law("color", n))]
            pose = [(u, len(posed), law(u, len(posed))) for u in ("label", "geometry", "prep:points", "prep:obb",
                                                                  "pose6")]
            adaptive.append(WorldModel(scene, [], [], unit_calls=calls))
            t2 = seg + sum(s for _, _, s in calls + pose) + 0.001
            perception.append(_PosedP(scene, ["pd:6dof|cd:red"], 0.0005, t2, t4, seg, seg, posed=posed))
            grounding.append(_PosedG(len(posed), n, _sg_cost(len(posed)), _sg_cost(n), pose_calls=pose))
    t12 = sum(r.t1_s + r.t2_s for r in perception)
    measured = {"perception_ratio": sum(r.t4_s for r in perception) / t12, "sg_ratio": 1.0}
    return perception, grounding, complete, adaptive, measured


@pytest.mark.parametrize("seed", range(5))
def test_the_bound_is_not_below_the_ratio_its_run_measured(seed, monkeypatch):
    perception, grounding, complete, adaptive, measured = _synthetic_run(seed, noise=0.05)
    # the ninth session's eval fitted pd:6dof on the complete batches alone (the registrations after grounding
    # never reached the fit): now they do, beside the complete and adaptive runs' batches
    b = bounds.corpus_bounds(perception, grounding, complete, measured, adaptive)
    assert b.costs["pose6"]["samples"] == len(complete) + sum(len(g.pose_calls) // 5 for g in grounding)
    # the bound is mean T4 over the mean predicted T2, so it is at least the measured ratio over the largest
    # T2 prediction ratio: where the model predicts every T2 within X = 10%, at most X below the measured ratio
    assert b.t2_predicted_max <= 1.1 and b.t4_predicted_median < 1.0  # (the line under-prices the big batches)
    assert b.perception_bound >= b.perception_measured / b.t2_predicted_max >= b.perception_measured / 1.1
    assert b.costs["pose6"]["median_error"] < 0.2 and b.costs["pose6"]["rms_s"] > 0
    text = "\n".join(bounds.bounds_markdown(b))
    assert "The cost model against the run" in text and "rms residual (ms)" in text
    # a cost model that over-prices the adaptive runs (here: every unit's fixed cost doubled) says so
    doubled = {u: bounds.Cost(2 * c.fixed_s + 0.01, c.per_item_s) for u, c in bounds.perception_costs(
        [*complete.values(), *adaptive], [c for g in grounding for c in g.pose_calls]).items()}
    monkeypatch.setattr(bounds, "perception_costs", lambda wms, calls=(): doubled)
    over = bounds.corpus_bounds(perception, grounding, complete, measured, adaptive)
    assert over.t2_predicted_max > 1.1 and over.perception_bound < over.perception_measured
