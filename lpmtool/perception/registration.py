"""Model-based 6-DOF pose: register a catalogue model (`shape_models`) to one candidate's points.

Point-to-plane ICP (`icp`: NumPy + a SciPy k-d tree on the model; Open3D's ICP measured 25–47 ms per object
here, this one a few ms on the same points), seeded by the candidate's upright oriented box:

1. seeds: the box's yaw times each of the 24 axis rotations, one per class of the model's symmetries (a
   crackers box has 6 distinct seeds, a can 3: standing, lying along either footprint axis, a ball 1); each seed
   is scored by how well the rotated model's extent explains the box's extent (for kinds that come in several
   sizes, after the best common scale), and the best `SEEDS` seeds of all the model kinds asked for are kept;
   a seed's centre is the box's footprint centre at the points' top minus half the seed's height (so an
   object resting on another one starts at the right height);
2. each seed runs `COARSE_ITERATIONS` steps of robust (Tukey-weighted) point-to-plane ICP on a strided
   subsample of the points; scaled kinds (gears, blocks, balls, cups) also fit their scale, clamped to the
   catalogue's range;
3. the seed with the lowest robust residual is refined on more points.

The scene points are matched to the model (every visible point has a model point, while most of the model is
out of view), which is what a one-sided view of an object needs.

4. restarts: a fit still poor after that (residual above `RESTART_RESIDUAL`) is refined again from copies of
   itself shifted `RESTART_SHIFT` along each of the model's axes, the lowest residual winning: a cup lying on its
   side slides along its axis into a minimum several mm off (its side does not hold it, the rim does), and
   on a synthetic lying cup the shifted restart finds the pose (0.2 mm) that the seeds miss (6.5 mm).

4b. global registration: a fit still above `GLOBAL_RESIDUAL` after the restarts is searched for without a seed,
   Open3D's FPFH features matched by RANSAC (`global_registration.global_poses`, through `lpmtool.o3d`;
   seeded, so deterministic), and the RANSAC pose refined by the ICP replaces the fit when it scores lower
   (`_score`: residual and free space). On the 30 benchmark piles 74 of 561 fits go there (median pose CPU per pile +2%, load ~13); it
   turned 4 of the 12 poor fits of the right kind into good poses (a lying can fitted standing, a pudding box
   a quarter turn off) and made one wrong-model fit worse. FPFH + RANSAC alone, in place of the box seeds, is
   no substitute: on flat boxes and cubes it often finds no consensus (ENVIRONMENT.md), and an exhaustive seed
   search measured earlier on clutter01..05 did not help either (22 vs 21 wrong poses, docs/PERCEPTION.md).

5. flips: the fit is refined again from each half-turn of the placed model about its own axes that its
   symmetries do not make the same pose (`flip_turns`), once where the fit is and once with the flipped axes'
   centre at the middle of the points along them, the lowest score winning (`_score`: the residual, plus
   `FREE_WEIGHT` per unit share of the placed model in space the camera saw through, `View.free_space`). A
   bottle or a cup lying on its side shows the same box both ways round, and the seeds' search stops at the
   first fit within `GOOD_ENOUGH`: on the 30 benchmark piles a third of the wrong poses with a good residual
   were such end-for-end flips (a lying cup 180° off at 0.3 mm, a bleach bottle 75 mm along its axis at
   0.2 mm). The residual alone tells them apart only above the model's sampling noise (1,500 points a model:
   0.1-0.2 mm between symmetric copies of one pose); the free space settles most of the rest.

`explain` (and `explain_many`) answer "which catalogue model explains these points, and how well" for callers
that hold points only (segmentation's hypothesis tests): the upright box is computed from the points, and
``residual <= EXPLAINED_RESIDUAL`` means one model explains them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lpmtool.perception.bbox import OrientedBox
from lpmtool.perception.global_registration import global_poses
from lpmtool.perception.icp import _icp_batch, _Job, _tree
from lpmtool.perception.shape_models import ShapeModel, axis_rotations, library

SEEDS = 3
COARSE_POINTS, FINE_POINTS = 60, 150
COARSE_ITERATIONS, FINE_ITERATIONS = 6, 8
TOP_BAND, MISSING_DISTANCE = 0.01, 0.006  # m: the band under the top that must be seen; "seen" distance
MISSING_WEIGHT = 0.004  # m of residual per unit share of missing top surface
REFIT_RESIDUAL = 0.002  # m: a final residual above this tries the fallback kinds too
PCA_SEED_PENALTY = 0.05  # seeds from the principal axes rank after equally good upright-box seeds
MISSING_TILT = 0.9  # cos 26°: the missing-top test applies to models placed upright or upside down only
MISSING_STRIDE = 3  # every 3rd model point is enough to see missing top surface
SCENE_TREE_POINTS = 1500  # at most about this many points answer "is this model point seen?"
GOOD_ENOUGH = 0.001  # m: a coarse residual below this (sensor noise level) is not worth trying other seeds
RESTART_RESIDUAL = 0.001  # m: a final residual above this is refined again from shifted copies (step 4)
RESTART_SHIFT = 0.008  # m
EXPLAINED_RESIDUAL = 0.002  # m: points whose best registration is within this are explained by that model
FLIP_MARGIN = 0.00002  # m: a flipped fit replaces the fit only when its score is lower by more than this
FREE_MARGIN = 0.008  # m: a model point this much nearer the camera than the depth seen there is in free space
FREE_WEIGHT = 0.004  # m of score per unit share of the placed model's points in free space
FREE_STRIDE = 3  # every 3rd model point (500) for the free-space test
GLOBAL_RESIDUAL = RESTART_RESIDUAL  # m: a fit still above this after the restarts gets the global registration


@dataclass(frozen=True)
class Registration:
    """A model placed in the table frame: point ``m`` of the model is at ``scale * rotation @ m + translation``."""

    kind: str
    rotation: np.ndarray
    translation: np.ndarray
    scale: float
    residual: float  # m: robust mean point-to-plane distance of the points to the placed model
    extent: np.ndarray | None = None  # (3,) m: the placed model's box in its own frame (scale * model extent)

    @property
    def explained(self) -> bool:
        """Whether the model explains the points (`EXPLAINED_RESIDUAL`)."""
        return self.residual <= EXPLAINED_RESIDUAL

    @property
    def matrix(self) -> np.ndarray:
        """(4, 4) model frame -> table frame, the scale included in the rotation block."""
        m = np.eye(4)
        m[:3, :3] = self.scale * self.rotation
        m[:3, 3] = self.translation
        return m

    @property
    def quaternion(self) -> np.ndarray:
        return rotation_to_quaternion(self.rotation)


@dataclass(frozen=True)
class View:
    """What the camera saw, for the free-space test of a placed model: the depth image (z-depth, metres, NaN or
    non-positive where nothing was seen), the pinhole matrix, and the table frame -> camera frame transform."""

    depth: np.ndarray
    intrinsics: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray

    @classmethod
    def of(cls, camera, table, depth: np.ndarray) -> View:  # noqa: ANN001 - observation.Camera, table.TablePlane
        """The view of `camera` over `table` (its table frame: world = table_point @ rotation + origin)."""
        ext = np.asarray(camera.extrinsics, float)
        rot = ext[:3, :3] @ np.asarray(table.rotation, float).T
        return cls(depth=np.asarray(depth), intrinsics=np.asarray(camera.intrinsics, float), rotation=rot,
                   translation=ext[:3, :3] @ np.asarray(table.origin, float) + ext[:3, 3])

    @property
    def camera_position(self) -> np.ndarray:
        """The camera centre in the table frame."""
        return -self.rotation.T @ self.translation

    def free_space(self, model: ShapeModel, rotation: np.ndarray, translation: np.ndarray, scale: float) -> float:
        """Share of the placed model's points (every `FREE_STRIDE`-th) that lie in space the camera saw through:
        more than `FREE_MARGIN` nearer than the depth seen at their pixel. Points behind what the camera saw
        (hidden by the object itself or by another one) and points outside the image are not counted against
        the pose; a pose that puts surface where the camera saw the table behind is."""
        placed = scale * (model.points[::FREE_STRIDE] @ rotation.T) + translation
        cam = placed @ self.rotation.T + self.translation
        z = cam[:, 2]
        front = z > 1e-3
        if not front.any():
            return 0.0
        k = self.intrinsics
        u = np.rint(k[0, 0] * cam[front, 0] / z[front] + k[0, 2]).astype(np.int64)
        v = np.rint(k[1, 1] * cam[front, 1] / z[front] + k[1, 2]).astype(np.int64)
        h, w = self.depth.shape
        inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
        if not inside.any():
            return 0.0
        seen = self.depth[v[inside], u[inside]].astype(np.float64)
        with np.errstate(invalid="ignore"):
            violated = (seen > z[front][inside] + FREE_MARGIN) & np.isfinite(seen)
        return float(violated.sum() / len(placed))


def rotation_to_quaternion(r: np.ndarray) -> np.ndarray:
    """(x, y, z, w) of a rotation matrix, w >= 0."""
    m = np.asarray(r, float)
    tr = np.trace(m)
    if tr > 0:
        s = 2 * np.sqrt(tr + 1)
        q = np.array([(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4])
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2 * np.sqrt(1 + m[i, i] - m[j, j] - m[k, k])
        q = np.zeros(4)
        q[i] = s / 4
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
        q[3] = (m[k, j] - m[j, k]) / s
    q /= np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def _rz(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def seed_rotations(model: ShapeModel) -> list[np.ndarray]:
    """One axis rotation per class of the model's symmetries (model frame -> box frame)."""
    reps = _SEED_ROTATIONS.get(model.kind)
    if reps is not None:
        return reps
    reps = _SEED_ROTATIONS[model.kind] = []
    for r in axis_rotations():
        if not any(np.allclose(r, rep @ s) for rep in reps for s in model.symmetries):
            reps.append(r)
    return reps


_SEED_ROTATIONS: dict[str, list[np.ndarray]] = {}  # kind -> its seed rotations, found once per process


def warm_up() -> None:
    """Load the model library and build every model's k-d tree (once per process)."""
    for model in library().values():
        _tree(model)
        seed_rotations(model)


def _seed_score(model: ShapeModel, rot: np.ndarray, box_extent: np.ndarray) -> tuple[float, float]:
    """(mismatch, scale): mean |log| ratio of the box's extent to the seed's, after the best allowed scale."""
    seen = np.abs(rot) @ model.extent
    ratio = np.log(np.maximum(box_extent, 1e-3) / seen)
    lo, hi = model.scale_range
    scale = float(np.clip(np.exp(np.median(ratio)), lo, hi)) if model.scalable else 1.0
    return float(np.mean(np.abs(ratio - np.log(scale)))), scale


def _subsample(points: np.ndarray, n: int) -> np.ndarray:
    step = max(1, len(points) // n)
    return points[::step]


def _missing_top(model: ShapeModel, rotation: np.ndarray, translation: np.ndarray, scale: float, scene_tree,
                 top: float) -> float:
    """Share of the placed model's upward faces near the points' top that no point shows. Point-to-scene
    residuals cannot see missing surface: an upside-down cup explains a cup's visible points as well as an
    upright one, but its closed bottom would face the camera where the scene shows the opening.

    Only for a model placed upright or upside down (its z axis within `MISSING_TILT` of vertical), the case the
    test is for: on a cup lying on its side the faces near the top include the inside's ceiling, hidden by the
    cup's own wall, and the penalty (0.28 of them unseen at the true pose of a rendered lying cup) made a pose
    7 mm off win."""
    if abs(float(rotation[2, 2])) < MISSING_TILT:
        return 0.0
    placed = scale * (model.points[::MISSING_STRIDE] @ rotation.T) + translation
    up = (model.normals[::MISSING_STRIDE] @ rotation.T)[:, 2]
    sel = (np.abs(up) > 0.8) & (placed[:, 2] > top - TOP_BAND)
    if sel.sum() < 5:
        return 0.0
    dist, _ = scene_tree.query(placed[sel], distance_upper_bound=MISSING_DISTANCE)
    return float(np.mean(~np.isfinite(dist)))


def _pca_frame(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rotation with the points' principal axes as columns, right-handed; extents along them; box centre)."""
    sample = points[:: max(1, len(points) // 600)]
    mean = sample.mean(axis=0)
    _, vecs = np.linalg.eigh(np.cov((sample - mean).T))
    frame = vecs[:, ::-1].copy()  # major axis first
    if np.linalg.det(frame) < 0:
        frame[:, 2] = -frame[:, 2]
    local = points @ frame
    lo, hi = local.min(axis=0), local.max(axis=0)
    return frame, hi - lo, frame @ (0.5 * (lo + hi))


def register(points: np.ndarray, box: OrientedBox, kinds: Sequence[str],
             models: dict[str, ShapeModel] | None = None, fallback: Sequence[str] = ()) -> Registration:
    """The best registration of any of `kinds` to `points` (table frame), seeded by `box`.

    When the best fit is still poor (residual above `REFIT_RESIDUAL`: a wrong label, or an object lying in
    a way the box does not show) the `fallback` kinds are tried too and the lowest residual wins.
    """
    return register_many([(points, box, kinds, fallback)], models)[0]


@dataclass
class _Candidate:
    """What the seeds and the ICP of one registration read of its points."""

    points: np.ndarray
    box: OrientedBox
    top: float
    scene_tree: object
    frames: list[tuple[np.ndarray, np.ndarray, np.ndarray | None]]
    coarse: np.ndarray
    fine: np.ndarray


def _candidate(points: np.ndarray, box: OrientedBox) -> _Candidate:
    from scipy.spatial import cKDTree

    points = np.asarray(points, float)
    pca_rot, pca_extent, pca_centre = _pca_frame(points)
    # seed frames: the upright box (objects standing or lying flat) and the points' principal axes (leaning)
    return _Candidate(points=points, box=box, top=float(points[:, 2].max()),
                      scene_tree=cKDTree(points[:: max(1, len(points) // SCENE_TREE_POINTS)]),
                      frames=[(_rz(box.yaw), box.extent, None), (pca_rot, pca_extent, pca_centre)],
                      coarse=_subsample(points, COARSE_POINTS), fine=_subsample(points, FINE_POINTS))


def _seed_table(model: ShapeModel) -> tuple[list[np.ndarray], np.ndarray]:
    """The model's seed rotations and the extent each shows in the box frame (``|R| @ extent``), built once."""
    hit = _SEED_TABLES.get(model.kind)
    if hit is None:
        rots = seed_rotations(model)
        hit = _SEED_TABLES[model.kind] = (rots, np.stack([np.abs(r) @ model.extent for r in rots]))
    return hit


_SEED_TABLES: dict[str, tuple[list[np.ndarray], np.ndarray]] = {}


def _seeds(c: _Candidate, kind_list: Sequence[str], models: dict[str, ShapeModel]) -> list[tuple]:
    """The best `SEEDS` seeds (kind, rotation, centre, scale) of these kinds, best explained first: every seed
    rotation of every kind in both frames scored at once (`_seed_score` of each, tested), in a stable order (kind, then
    rotation, then frame) among equal scores."""
    extents = np.maximum(np.stack([extent for _, extent, _ in c.frames]), 1e-3)  # (frames, 3)
    keys, scales, index = [], [], []
    for kind in kind_list:
        model = models[kind]
        rots, seen = _seed_table(model)
        ratio = np.log(extents[:, None, :] / seen[None])  # (frames, rotations, 3)
        if model.scalable:
            lo, hi = model.scale_range
            scale = np.clip(np.exp(np.median(ratio, axis=2)), lo, hi)
        else:
            scale = np.ones(ratio.shape[:2])
        mismatch = np.mean(np.abs(ratio - np.log(scale)[:, :, None]), axis=2)
        keys.append((mismatch + PCA_SEED_PENALTY * np.arange(len(c.frames))[:, None]).T.ravel())  # rotation-major
        scales.append(scale.T.ravel())
        index.extend((kind, r, f) for r in range(len(rots)) for f in range(len(c.frames)))
    order = np.argsort(np.concatenate(keys), kind="stable")[:SEEDS]
    scales_all = np.concatenate(scales)
    out = []
    for j in order.tolist():
        kind, r, f = index[j]
        model, rot, scale = models[kind], _seed_table(models[kind])[0][r], float(scales_all[j])
        frame, _, centre = c.frames[f]
        if centre is None:  # upright box: its footprint centre, the top at the points' top
            height = float((np.abs(rot) @ model.extent)[2]) * scale
            centre = np.array([c.box.center[0], c.box.center[1], c.top - height / 2])
        out.append((kind, frame @ rot, centre, scale))
    return out


def _fit_many(cands: Sequence[_Candidate], kind_lists: Sequence[Sequence[str]], models: dict[str, ShapeModel]
              ) -> list[tuple[float, str, np.ndarray, np.ndarray, float]]:
    """Per candidate, its best registration among its kinds: each seed, best explained first, gets a coarse
    ICP until one fits to sensor noise (`GOOD_ENOUGH`); the best is refined on more points. The candidates'
    n-th seeds run as one batch (`_icp_batch`)."""
    seeds = [_seeds(c, kinds, models) for c, kinds in zip(cands, kind_lists, strict=True)]
    if any(not s for s in seeds):
        raise AssertionError("register() needs at least one model kind")
    best: list[tuple | None] = [None] * len(cands)
    done = [False] * len(cands)
    for n in range(SEEDS):
        todo = [i for i in range(len(cands)) if not done[i] and n < len(seeds[i])]
        if not todo:
            break
        jobs = [_Job(models[seeds[i][n][0]], cands[i].coarse, seeds[i][n][1], seeds[i][n][2], seeds[i][n][3])
                for i in todo]
        for i, job, (r, t, s, res) in zip(todo, jobs, _icp_batch(jobs, COARSE_ITERATIONS, models), strict=True):
            c = cands[i]
            res += MISSING_WEIGHT * _missing_top(job.model, r, t, s, c.scene_tree, c.top)
            if best[i] is None or res < best[i][0]:
                best[i] = (res, job.model.kind, r, t, s)
            if res < GOOD_ENOUGH:  # the seeds come best-explained first: a fit this close ends the search
                done[i] = True
    jobs = [_Job(models[b[1]], c.fine, b[2], b[3], b[4]) for c, b in zip(cands, best, strict=True)]
    out = []
    for c, job, (r, t, s, res) in zip(cands, jobs, _icp_batch(jobs, FINE_ITERATIONS, models), strict=True):
        out.append((res + MISSING_WEIGHT * _missing_top(job.model, r, t, s, c.scene_tree, c.top),
                    job.model.kind, r, t, s))
    return out


def _restart(cands: Sequence[_Candidate], fits: Sequence[tuple], models: dict[str, ShapeModel]
             ) -> list[tuple[float, str, np.ndarray, np.ndarray, float]]:
    """Per candidate, the best of its fit (residual, kind, rotation, translation, scale) refined again from six
    copies shifted `RESTART_SHIFT` along the placed model's axes (step 4 of the module docstring), or the fit
    itself when none is better."""
    jobs, owner = [], []
    for i, (c, (_, kind, r, t, sc)) in enumerate(zip(cands, fits, strict=True)):
        for axis in range(3):
            for sign in (-1.0, 1.0):
                jobs.append(_Job(models[kind], c.fine, r, t + sign * RESTART_SHIFT * r[:, axis], sc))
                owner.append(i)
    best = list(fits)
    for i, job, (r, t, sc, res) in zip(owner, jobs, _icp_batch(jobs, FINE_ITERATIONS, models), strict=True):
        c = cands[i]
        res += MISSING_WEIGHT * _missing_top(job.model, r, t, sc, c.scene_tree, c.top)
        if res < best[i][0]:
            best[i] = (res, job.model.kind, r, t, sc)
    return best


def _global(cands: Sequence[_Candidate], fits: Sequence[tuple], models: dict[str, ShapeModel],
            view: View | None = None) -> list[tuple[float, str, np.ndarray, np.ndarray, float]]:
    """Per candidate, its fit or, when better (`_score`), the best of its `global_poses` refined by the ICP
    (step 4b of the module docstring)."""
    camera = view.camera_position if view is not None else np.array([0.0, 0.0, 10.0])
    jobs, owner = [], []
    for i, (c, (_, kind, _, _, sc)) in enumerate(zip(cands, fits, strict=True)):
        for r, t in global_poses(c.points, models[kind], sc, camera):
            jobs.append(_Job(models[kind], c.fine, r, t, sc))
            owner.append(i)
    return _keep_better(cands, fits, jobs, owner, models, view)


def _keep_better(cands: Sequence[_Candidate], fits: Sequence[tuple], jobs: list[_Job], owner: list[int],
                 models: dict[str, ShapeModel], view: View | None, margin: float = 0.0) -> list[tuple]:
    """Per candidate, its fit or the best of its alternative `jobs` (``owner[j]``: job j's candidate) refined by
    the fine ICP, when that scores (`_score`) lower by more than `margin`."""
    best = list(fits)
    scores = [_score(fit, models, view) for fit in fits]
    for i, job, (r, t, sc, res) in zip(owner, jobs, _icp_batch(jobs, FINE_ITERATIONS, models), strict=True):
        c = cands[i]
        fit = (res + MISSING_WEIGHT * _missing_top(job.model, r, t, sc, c.scene_tree, c.top), job.model.kind, r, t, sc)
        score = _score(fit, models, view)
        if score < scores[i] - margin:
            best[i], scores[i] = fit, score
    return best


_HALF_TURNS = (np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0]))
_FLIP_TURNS: dict[str, list[np.ndarray]] = {}


def flip_turns(model: ShapeModel) -> list[np.ndarray]:
    """The half-turns about the model's x, y and z axes (model frame) that give a pose other than the model's own
    and each other's under its symmetries: boxes, cans and balls have none, a cup or a bottle one (end for
    end)."""
    hit = _FLIP_TURNS.get(model.kind)
    if hit is None:
        hit = []
        for turn in _HALF_TURNS:
            if not any(np.allclose(turn, rep @ sym) for rep in [np.eye(3), *hit] for sym in model.symmetries):
                hit.append(turn)
        _FLIP_TURNS[model.kind] = hit
    return hit


def _score(fit: tuple, models: dict[str, ShapeModel], view: View | None) -> float:
    """What the flips are ranked by: the residual, plus `FREE_WEIGHT` per unit share of the placed model in free
    space when the camera's view is known."""
    res, kind, r, t, sc = fit
    return res if view is None else res + FREE_WEIGHT * view.free_space(models[kind], r, t, sc)


def _flip(cands: Sequence[_Candidate], fits: Sequence[tuple], models: dict[str, ShapeModel],
          view: View | None = None) -> list[tuple[float, str, np.ndarray, np.ndarray, float]]:
    """Per candidate, its fit (residual, kind, rotation, translation, scale) or the best of its flips refined
    (step 5 of the module docstring) when that scores (`_score`) lower by more than `FLIP_MARGIN`."""
    jobs, owner = [], []
    for i, (c, (_, kind, r, t, sc)) in enumerate(zip(cands, fits, strict=True)):
        model = models[kind]
        for turn in flip_turns(model):
            rot = r @ turn
            reversed_axes = rot[:, np.diag(turn) < 0]  # (3, 2) table-frame directions the turn reverses
            along = c.fine @ reversed_axes
            middle = t + reversed_axes @ (0.5 * (along.min(axis=0) + along.max(axis=0)) - t @ reversed_axes)
            for centre in (t, middle):
                jobs.append(_Job(model, c.fine, rot, centre, sc))
                owner.append(i)
    return _keep_better(cands, fits, jobs, owner, models, view, FLIP_MARGIN)


def _polish(cands: Sequence[_Candidate], fits: list[tuple], models: dict[str, ShapeModel], restart: bool,
            global_search: bool, view: View | None) -> list[tuple]:
    """Steps 4 and 4b on the fits above `RESTART_RESIDUAL` (`GLOBAL_RESIDUAL`): the restarts, then the global
    registration, each for the fit's own kind (before any fallback kind is tried: a half-hidden can fitted
    poorly at first is still a can, and a cup explained its points better than the can's first fit did)."""
    best = list(fits)
    steps = ([(RESTART_RESIDUAL, lambda c, f: _restart(c, f, models))] if restart else []) + \
        ([(GLOBAL_RESIDUAL, lambda c, f: _global(c, f, models, view))] if restart and global_search else [])
    for threshold, step in steps:
        poor = [i for i, b in enumerate(best) if b[0] > threshold]
        if poor:
            for i, fit in zip(poor, step([cands[i] for i in poor], [best[i] for i in poor]), strict=True):
                best[i] = fit
    return best


def register_many(problems: Sequence[tuple[np.ndarray, OrientedBox, Sequence[str], Sequence[str]]],
                  models: dict[str, ShapeModel] | None = None, restart: bool = True, flips: bool = True,
                  global_search: bool = True, view: View | None = None) -> list[Registration]:
    """`register` of each (points, box, kinds, fallback), the ICP of all of them batched: the same result for
    each as `register` alone, at a fraction of the time per candidate when there are many. ``restart=False``
    leaves out steps 4 and 4b (the restarts and the global registration of poor fits), ``global_search=False``
    step 4b alone: a fit within `RESTART_RESIDUAL` is the same either way;
    ``flips=False`` leaves out step 5 (`check_flips` runs it on such a fit later); `view`, the camera's, lets
    step 5 rank the flips by free space too (`View.free_space`)."""
    models = models or library()
    cands = [_candidate(points, box) for points, box, _, _ in problems]
    best = _polish(cands, _fit_many(cands, [kinds for _, _, kinds, _ in problems], models), models,
                   restart, global_search, view)
    retry = [i for i, (b, (_, _, kinds, fallback)) in enumerate(zip(best, problems, strict=True))
             if b[0] > REFIT_RESIDUAL and any(k not in kinds for k in fallback)]
    if retry:
        others = [[k for k in problems[i][3] if k not in problems[i][2]] for i in retry]
        alts = _polish([cands[i] for i in retry], _fit_many([cands[i] for i in retry], others, models), models,
                       restart, global_search, view)
        for i, alt in zip(retry, alts, strict=True):
            best[i] = min(best[i], alt, key=lambda b: b[0])
    if flips:
        best = _flip(cands, best, models, view)
    return [_registration(fit, models) for fit in best]


def _registration(fit: tuple, models: dict[str, ShapeModel]) -> Registration:
    res, kind, r, t, s = fit
    return Registration(kind=kind, rotation=r, translation=t, scale=s, residual=res,
                        extent=s * np.asarray(models[kind].extent, float))


def check_flips(problems: Sequence[tuple[np.ndarray, OrientedBox, Registration]],
                models: dict[str, ShapeModel] | None = None, view: View | None = None) -> list[Registration]:
    """Step 5 (the flips) of each (points, box, registration) made without it (``register_many(...,
    flips=False)``): what `register_many` with flips returns for those points, bit for bit, when the registration
    needed no restart and no fallback."""
    models = models or library()
    cands = [_candidate(points, box) for points, box, _ in problems]
    fits = [(reg.residual, reg.kind, reg.rotation, reg.translation, reg.scale) for _, _, reg in problems]
    return [_registration(fit, models) for fit in _flip(cands, fits, models, view)]


def fit_kinds(point_sets: Sequence[np.ndarray], kinds: Sequence[str] | Sequence[Sequence[str]] | None = None,
              models: dict[str, ShapeModel] | None = None, restart: bool = False) -> list[dict[str, Registration]]:
    """For each (N, 3) table-frame point set, its registration to each of `kinds` (default every kind of
    `models`; or one list of kinds per point set) on its own: the seeds of one kind never compete with another
    kind's for the `SEEDS` tried (a lying cup's box is explained better by a cube's seeds than by the cup's, but
    only the cup model fits it). All the fits run as one batch, by default without the restarts of poor fits
    (what a label needs is how well each kind fits, not the last millimetre of a poor fit's pose), never with
    the global registration or the flips (steps 4b and 5, the pose element's); each answer
    is independent of the others in the call (`register_many`)."""
    from lpmtool.perception.bbox import oriented_box

    models = models or library()
    if kinds is None or (len(kinds) and isinstance(kinds[0], str)):
        per_set = [list(kinds) if kinds is not None else list(models)] * len(point_sets)
    else:
        per_set = [list(k) for k in kinds]
    problems, owner = [], []
    for i, (p, kind_list) in enumerate(zip(point_sets, per_set, strict=True)):
        pts = np.asarray(p, float)
        box = oriented_box(pts)
        problems.extend((pts, box, [k], ()) for k in kind_list)
        owner.extend([i] * len(kind_list))
    out: list[dict[str, Registration]] = [{} for _ in point_sets]
    for i, reg in zip(owner, register_many(problems, models, restart=restart, flips=False, global_search=False), strict=True):
        out[i][reg.kind] = reg
    return out


def explain_many(point_sets: Sequence[np.ndarray], kinds: Sequence[str] | None = None,
                 models: dict[str, ShapeModel] | None = None) -> list[Registration]:
    """For each (N, 3) table-frame point set, its best registration over `kinds` (default every kind), each kind
    fitted on its own (`fit_kinds`), seeded by the points' own upright box; ``Registration.explained`` says
    whether that model explains the points."""
    return [min(fits.values(), key=lambda r: r.residual)
            for fits in fit_kinds(point_sets, kinds, models, restart=True)]


def explain(points: np.ndarray, kinds: Sequence[str] | None = None,
            models: dict[str, ShapeModel] | None = None) -> Registration:
    """`explain_many` of one point set."""
    return explain_many([points], kinds, models)[0]
