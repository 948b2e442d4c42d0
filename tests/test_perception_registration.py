"""Model-based 6-DOF pose: registration recovers known poses on synthetic one-sided clouds (tilted ones too),
the model library is current, and pose errors are symmetry-aware."""

from __future__ import annotations

import numpy as np
import pytest

from lpmtool.evaluation.pose import rotation_error_deg
from lpmtool.perception.bbox import oriented_box
from lpmtool.perception.icp import _rodrigues
from lpmtool.perception.pose import Pose6Detector, model_kinds
from lpmtool.perception.registration import _rz, register, register_many, rotation_to_quaternion
from lpmtool.perception.shape_models import library
from lpmtool.shape_library import current, sample_surface
from lpmtool.world.catalogue import catalogue
from lpmtool.world.render import object_mesh

EYE = np.array([-0.55, 0.0, 0.7])  # roughly where the head camera is


def one_sided_cloud(kind: str, rotation: np.ndarray, translation, scale: float = 1.0, seed: int = 1) -> np.ndarray:
    """Surface points of `kind` at a pose, only those facing EYE and above the table, with 0.8 mm noise."""
    rng = np.random.default_rng(seed)
    mesh = object_mesh(catalogue().kind(kind), scale)
    pts, nrm = sample_surface(mesh.vertices, mesh.indices.astype(np.int64), 6000, rng)
    pts = pts @ rotation.T + np.asarray(translation, float)
    nrm = nrm @ rotation.T
    seen = (np.einsum("ij,ij->i", nrm, EYE - pts) > 0) & (pts[:, 2] > 0.003)
    return pts[seen] + rng.normal(0, 0.0008, (int(seen.sum()), 3))


CASES = [
    ("crackers_box", _rz(0.4), (0.10, 0.10, 0.03), 1.0),  # lying flat, as shipped
    ("mustard_sauce_bottle", _rz(-0.7), (0.0, -0.1, 0.095), 1.0),  # standing, elliptic section
    ("mustard_sauce_bottle", _rodrigues(np.array([np.pi / 2, 0.0, 0.0])), (0.0, -0.1, 0.029), 1.0),  # on its side
    ("chips_can", _rz(0.3) @ _rodrigues(np.array([0.0, 0.35, 0.0])), (0.1, 0.2, 0.13), 1.0),  # leaning 20°
    ("cube", _rodrigues(np.array([0.3, 0.2, 0.5])), (0.05, 0.0, 0.04), 1.1),  # tilted block, scaled
    ("cup", _rz(1.0), (0.0, 0.0, 0.04), 1.05),  # open top: must not come out upside down
    ("ball", np.eye(3), (0.0, 0.0, 0.032), 1.07),
]


@pytest.mark.parametrize(("kind", "rotation", "translation", "scale"), CASES,
                         ids=[f"{c[0]}-{i}" for i, c in enumerate(CASES)])
def test_registration_recovers_a_known_pose(kind, rotation, translation, scale):
    points = one_sided_cloud(kind, rotation, translation, scale)
    reg = register(points, oriented_box(points), [kind])
    assert reg.kind == kind
    assert np.linalg.norm(reg.translation - np.asarray(translation)) < 0.003
    rot_err = rotation_error_deg(reg.quaternion, rotation_to_quaternion(rotation), kind)
    assert rot_err is None or rot_err < 3.0
    assert abs(reg.scale - scale) < 0.05


def test_a_batch_registers_each_candidate_exactly_as_alone():
    """`register_many` runs the candidates' ICP in lockstep; each result is bit-identical to registering that
    candidate alone, whatever else is in the batch (so complete perception, which batches every candidate,
    gives a candidate the pose an adaptive run gives it), fallback kinds included."""
    problems = []
    for i, (kind, rotation, translation, scale) in enumerate(CASES):
        points = one_sided_cloud(kind, rotation, translation, scale, seed=i + 3)
        problems.append((points, oriented_box(points), [kind], ()))
    # a wrong kind with every kind as fallback: the poor fit retries the others inside the batch
    problems.append((problems[1][0], problems[1][1], ["ball"], tuple(library())))
    together = register_many(problems)
    for (points, box, kinds, fallback), reg in zip(problems, together, strict=True):
        alone = register(points, box, kinds, fallback=fallback)
        assert reg.kind == alone.kind and reg.scale == alone.scale and reg.residual == alone.residual
        assert np.array_equal(reg.rotation, alone.rotation) and np.array_equal(reg.translation, alone.translation)
    assert together[-1].kind == "mustard_sauce_bottle"
    assert [r.kind for r in register_many(problems[::-1])][::-1] == [r.kind for r in together]


def test_the_seeds_scored_at_once_are_the_seeds_scored_one_by_one():
    """`_seeds` scores every seed rotation of every kind in both frames in one pass; the best three, their
    order and their scales are those of scoring each seed alone (`_seed_score`) and sorting stably."""
    from lpmtool.perception.registration import (
        PCA_SEED_PENALTY,
        SEEDS,
        _candidate,
        _seed_score,
        _seeds,
        seed_rotations,
    )

    models = library()
    for i, (kind, rotation, translation, scale) in enumerate(CASES):
        points = one_sided_cloud(kind, rotation, translation, scale, seed=i + 11)
        c = _candidate(points, oriented_box(points))
        one_by_one = []
        for k in models:
            for rot in seed_rotations(models[k]):
                for f, (frame, extent, _) in enumerate(c.frames):
                    mismatch, s = _seed_score(models[k], rot, extent)
                    one_by_one.append((mismatch + PCA_SEED_PENALTY * f, k, frame @ rot, s))
        one_by_one.sort(key=lambda x: x[0])
        at_once = _seeds(c, list(models), models)
        assert [x[1] for x in one_by_one[:SEEDS]] == [x[0] for x in at_once]
        for (_, _, rot, s), (_, rot2, _, s2) in zip(one_by_one[:SEEDS], at_once, strict=True):
            assert np.allclose(rot, rot2) and s == pytest.approx(s2, rel=1e-12)


def test_the_model_is_chosen_from_the_label_then_the_geometry():
    assert model_kinds("chips_can", "cylinder") == ["chips_can"]
    generic_round = model_kinds("other", "cylinder")
    assert set(generic_round) == {"gear", "cup"}
    assert "chips_can" in model_kinds(None, "cylinder") and "cube" not in model_kinds(None, "cylinder")
    assert set(model_kinds(None, None)) == set(library())


def test_the_registered_model_is_named_and_unknown_labels_pick_the_best_fit():
    points = one_sided_cloud("master_chef_can", _rz(0.2), (0.0, 0.0, 0.0695))
    out = Pose6Detector()([oriented_box(points)], [points], [{}])[0]
    assert out["pose_model"] == "master_chef_can"
    assert np.linalg.norm(out["position"] - [0.0, 0.0, 0.0695]) < 0.003


def test_without_points_the_upright_box_pose_is_kept():
    points = one_sided_cloud("cube", _rz(0.3), (0.0, 0.0, 0.025))
    box = oriented_box(points)
    out = Pose6Detector()([box])[0]
    assert out["pose_model"] is None
    assert np.allclose(out["position"], box.center)


def test_rotation_errors_ignore_the_object_symmetries():
    q = rotation_to_quaternion(_rz(0.3))
    half_turn = rotation_to_quaternion(_rz(0.3 + np.pi))
    spun = rotation_to_quaternion(_rz(1.7))
    assert rotation_error_deg(half_turn, q, "crackers_box") < 1e-6  # a box's half-turn about z
    assert rotation_error_deg(spun, q, "master_chef_can") < 1e-6  # any turn about a can's axis
    assert rotation_error_deg(spun, q, "crackers_box") > 50
    assert rotation_error_deg(spun, q, "ball") is None
    flipped = rotation_to_quaternion(_rodrigues(np.array([np.pi, 0.0, 0.0])))
    assert rotation_error_deg(flipped, [0, 0, 0, 1], "cup") > 170  # a cup upside down is wrong
    assert rotation_error_deg(flipped, [0, 0, 0, 1], "master_chef_can") < 1e-6


def test_the_shipped_model_library_matches_the_catalogue():
    assert current(), "rebuild: python -m lpmtool.shape_library"
    models = library()
    assert set(models) == set(catalogue().kinds)
    assert len(models["crackers_box"].symmetries) == 4 and len(models["cup"].symmetries) == 4


def test_perception_never_imports_the_world_the_simulator_or_the_evaluation():
    """Every perception module, the model library and the label model loaded: nothing of lpmtool.world (the
    simulator), lpmtool.evaluation (training renders scenes), PyBullet or Textual (issue 15: no import cycle)."""
    import subprocess
    import sys

    code = ("import sys, pkgutil, importlib, lpmtool.perception as p; "
            "[importlib.import_module(m.name) for m in pkgutil.iter_modules(p.__path__, 'lpmtool.perception.')]; "
            "p.shape_models.library(); p.Pipeline().label_model; "
            "print([m for m in sys.modules if m in ('lpmtool.world', 'lpmtool.evaluation') "
            "or m.startswith(('lpmtool.world.', 'lpmtool.evaluation.', 'pybullet', 'textual'))])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_no_perception_module_imports_the_world_or_the_evaluation_even_inside_a_function():
    """Statically, so a lazy import (the old label module trained through lpmtool.evaluation on first use)
    counts too: the evaluation and the training call into perception, never the reverse."""
    import ast
    from pathlib import Path

    import lpmtool.perception

    banned = ("lpmtool.evaluation", "lpmtool.world", "lpmtool.experiments", "lpmtool.models", "pybullet", "textual")
    found = []
    for path in sorted(Path(lpmtool.perception.__path__[0]).glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([node.module] if isinstance(node, ast.ImportFrom) and node.module else
                     [a.name for a in node.names] if isinstance(node, ast.Import) else [])
            found += [f"{path.name}: {n}" for n in names if n.split(".")[0] in ("pybullet", "textual")
                      or any(n == b or n.startswith(b + ".") for b in banned)]
    assert found == []


def test_explain_tells_one_model_from_two_objects_and_is_deterministic():
    """`explain` (segmentation's hypothesis test): a lying cup's points are explained by the cup model; a cup and
    a box side by side in one point set are explained by no single model; the same points give the same answer."""
    from lpmtool.perception.registration import EXPLAINED_RESIDUAL, explain, explain_many

    lying = _rz(0.5) @ _rodrigues(np.array([np.pi / 2, 0.0, 0.0]))
    cup = one_sided_cloud("cup", lying, (0.0, 0.0, 0.035), 1.0)
    box = one_sided_cloud("pudding_box", _rz(-0.3), (0.0, 0.12, 0.0175), 1.0, seed=2)
    one = explain(cup)
    assert one.kind == "cup" and one.explained and one.residual <= EXPLAINED_RESIDUAL
    assert np.allclose(one.extent, one.scale * library()["cup"].extent)
    assert np.allclose(one.matrix[:3, 3], one.translation) and np.linalg.norm(one.translation - [0, 0, 0.035]) < 0.004
    two = explain(np.vstack([cup, box]))
    assert not two.explained
    again = explain_many([np.vstack([cup, box]), cup])
    assert again[1].residual == one.residual and np.array_equal(again[1].rotation, one.rotation)
    assert again[0].residual == two.residual
