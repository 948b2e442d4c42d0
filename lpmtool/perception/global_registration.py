"""Global registration (step 4b of `registration`): poses of a catalogue model on points found without a seed,
Open3D's FPFH features matched by RANSAC (through `lpmtool.o3d`; seeded, so deterministic)."""

from __future__ import annotations

import numpy as np

from lpmtool.perception.shape_models import ShapeModel

GLOBAL_VOXELS = (0.010,)  # m: one FPFH + RANSAC run on points thinned to each of these voxel sizes
GLOBAL_ITERATIONS = 3000  # RANSAC iterations of each run
GLOBAL_SEED = 0  # Open3D's random seed, set before each RANSAC run: the same points give the same pose


_MODEL_FEATURES: dict[tuple[str, float, float], tuple] = {}


def _cloud(o3d, points: np.ndarray, normals: np.ndarray | None = None):  # noqa: ANN001, ANN202 - open3d types
    cloud = o3d.geometry.PointCloud()
    cloud.points = o3d.utility.Vector3dVector(np.asarray(points, np.float64))
    if normals is not None:
        cloud.normals = o3d.utility.Vector3dVector(np.asarray(normals, np.float64))
    return cloud


def _fpfh(o3d, cloud, voxel: float):  # noqa: ANN001, ANN202 - open3d types
    return o3d.pipelines.registration.compute_fpfh_feature(
        cloud, o3d.geometry.KDTreeSearchParamHybrid(radius=5 * voxel, max_nn=100))


def _model_features(o3d, model: ShapeModel, scale: float, voxel: float) -> tuple:  # noqa: ANN001
    """The model's points at `scale` thinned to `voxel`, with their FPFH features (kept per kind, scale, voxel)."""
    key = (model.kind, round(scale, 4), voxel)
    hit = _MODEL_FEATURES.get(key)
    if hit is None:
        cloud = _cloud(o3d, scale * model.points, model.normals).voxel_down_sample(voxel)
        if len(_MODEL_FEATURES) > 256:  # scaled kinds make a key per scale: keep the cache bounded
            _MODEL_FEATURES.clear()
        hit = _MODEL_FEATURES[key] = (cloud, _fpfh(o3d, cloud, voxel))
    return hit


def global_poses(points: np.ndarray, model: ShapeModel, scale: float, camera_position: np.ndarray
                 ) -> list[tuple[np.ndarray, np.ndarray]]:
    """(rotation, translation) of `model` at `scale` on `points` (table frame) found without any seed: Open3D's
    FPFH features matched by RANSAC (`open3d.pipelines.registration.registration_ransac_based_on_feature_matching`),
    one run per voxel size of `GLOBAL_VOXELS`, each after ``o3d.utility.random.seed(GLOBAL_SEED)`` (the same
    points give the same poses). The scene normals face `camera_position`. Runs that find no consensus are left
    out; the poses are rough (a voxel or two) and meant to be refined by the ICP."""
    from lpmtool.o3d import open3d

    o3d = open3d()
    reg = o3d.pipelines.registration
    out = []
    for voxel in GLOBAL_VOXELS:
        scene = _cloud(o3d, points).voxel_down_sample(voxel)
        if len(scene.points) < 10:
            continue
        scene.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2 * voxel, max_nn=30))
        scene.orient_normals_towards_camera_location(np.asarray(camera_position, np.float64))
        model_cloud, model_features = _model_features(o3d, model, scale, voxel)
        o3d.utility.random.seed(GLOBAL_SEED)
        found = reg.registration_ransac_based_on_feature_matching(
            model_cloud, scene, model_features, _fpfh(o3d, scene, voxel), True, 1.5 * voxel,
            reg.TransformationEstimationPointToPoint(False), 3,
            [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(1.5 * voxel)],
            reg.RANSACConvergenceCriteria(GLOBAL_ITERATIONS, 0.999))
        if found.fitness > 0:
            m = np.asarray(found.transformation, np.float64)
            out.append((m[:3, :3].copy(), m[:3, 3].copy()))
    return out
