"""`run_eval` on the real toolkit, end to end, on a two-scene slice of the shipped corpus.

Everything is real here (scenes rendered by PyBullet, the perception pipeline, the LPM and SG models trained in
the run); only the label network is a small one trained on this slice's own crops (the shipped one is trained on
first use in minutes), and the protocol is cut to keep the test to seconds.
"""

from __future__ import annotations

import json
import math
import shutil

import pytest

from lpmtool.experiments import EvalSettings, run_eval, write_results
from lpmtool.experiments.toolkit import RealToolkit
from lpmtool.paths import corpus_dir

pytestmark = [pytest.mark.slow, pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")]

SCENES = ("scene01", "scene02")
SETTINGS = EvalSettings(fractions=(0.5,), trials=1, folds=4, repeats=1, sg_folds=2, timed_per_scene=3,
                        quick=True)


def _slice_corpus(dst):
    """The shipped corpus restricted to SCENES (instructions, their gold records, the schemas)."""
    src = corpus_dir()
    dst.mkdir()
    shutil.copytree(src / "schema", dst / "schema")
    keep = set()
    lines = []
    for line in (src / "instructions.jsonl").read_text().splitlines():
        rec = json.loads(line)
        if rec["scene"] in SCENES:
            keep.add(rec["id"])
            lines.append(line)
    (dst / "instructions.jsonl").write_text("\n".join(lines) + "\n")
    gold = [line for line in (src / "gold.jsonl").read_text().splitlines()
            if json.loads(line)["instruction"] in keep]
    (dst / "gold.jsonl").write_text("\n".join(gold) + "\n")
    return len(keep)


def _small_label_model(models):
    """A small label MLP fitted on the crops of SCENES' candidates, labelled through the evaluator's matching."""
    import numpy as np

    from lpmtool.evaluation.label_training import _candidates_world_model
    from lpmtool.evaluation.matching import match_objects
    from lpmtool.perception.label import LabelClassifier, crops
    from lpmtool.world import get_ground_truth, get_observation

    x, y = [], []
    for scene in SCENES:
        obs, truth = get_observation(scene), get_ground_truth(scene)
        wm, _ = _candidates_world_model(obs)  # (and the table-frame points, unused: a crops-only net)
        label = {o.id: o.label or "other" for o in truth.objects}
        pixels = {o.id: o.pixels for o in wm.objects}
        for cid, tid in match_objects(wm, truth).items():
            x.append(crops(obs.rgb, [pixels[cid]])[0])
            y.append(label[tid])
    LabelClassifier(hidden_layer_sizes=(32,), max_iter=60).fit(np.stack(x), y).save(models / "label_mlp.npz")


@pytest.fixture(scope="module")
def real_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("real")
    n = _slice_corpus(root / "corpus")
    models = root / "models"
    models.mkdir()
    mp = pytest.MonkeyPatch()
    mp.setenv("LPMTOOL_MODELS", str(models))
    try:
        _small_label_model(models)
        toolkit = RealToolkit(str(root / "corpus"))
        results = run_eval(toolkit, SETTINGS, jobs=1)
        out = write_results(results, root / "results")
    finally:
        mp.undo()
    return n, results, out


def test_every_experiment_runs_on_the_real_chain(real_run):
    n, results, _ = real_run
    assert n == 20
    assert len(results.held_out) == n  # one held-out LPM prediction per instruction
    assert len(results.perception) == len(SCENES) * SETTINGS.timed_per_scene
    for r in results.perception:
        assert r.t4_s > 0 and r.t2_s > 0 and r.t1_s > 0
    head = results.headline()
    assert math.isfinite(head["perception_ratio"]) and head["perception_ratio"] > 0
    assert math.isfinite(head["sg_ratio"]) and head["sg_ratio"] > 0
    records = results.grounding  # the accuracies are the records' share of right answers, not any number
    assert head["sg_accuracy_adaptive"] == pytest.approx(sum(r.adaptive_correct for r in records) / len(records))
    assert head["sg_accuracy_complete"] == pytest.approx(sum(r.complete_correct for r in records) / len(records))


def test_adaptive_world_models_are_never_larger_than_complete(real_run):
    _, results, _ = real_run
    for r in results.perception:
        assert r.adaptive_objects <= r.complete_objects


def test_the_tables_are_written(real_run):
    _, _, out = real_run
    names = {p.name for p in out}
    assert {"table1.md", "table2.md", "table3.md", "figure4.png", "summary.md", "results.json"} <= names


def test_t2_includes_the_demand_driven_pose_of_what_the_constraints_name(real_run):
    _, results, _ = real_run
    grounding = {g.instruction: g for g in results.grounding}
    for r in results.perception:
        g = grounding[r.instruction]
        assert r.posed is not None and r.posed == g.posed and r.t2_pose_s == g.t2_pose_s
        assert (r.t2_pose_s > 0) == bool(r.posed) and r.t2_s > r.t2_pose_s
        assert len(r.posed) <= 2 * len(g.adaptive_constraints)  # referents and landmarks only
    assert any(r.posed for r in results.perception)
    assert math.isfinite(results.bounds["perception_bound"]) and results.bounds["perception_bound"] > 1
