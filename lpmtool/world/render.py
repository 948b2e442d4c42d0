"""Build a scene in PyBullet, let physics settle it, and render the head camera's RGB-D frame.

PyBullet runs in DIRECT mode with the CPU TinyRenderer (headless, deterministic). Each render uses its own
physics client, a fixed time step, solver and step count, so the same spec gives the same pixels bit for bit.

Camera: head-mounted on the robot's side of the table, `CAMERA_BACK` behind the near edge and `CAMERA_HEIGHT`
above the table top (both scaled with the table for large scenes), looking at the table centre; its vertical
field of view is chosen so the whole table fits in the frame. The frame is 640×480 up to the 100-object table
(every committed scene, every world of the paper's sizes); a larger table gets more pixels, not a wider view (the
view already holds the whole table): the resolution grows with the table's side beyond the 100-object table
(`LARGE_TABLE_SCALE`), so an object covers as many pixels as on that table — 906×680 at 200 objects, 1280×960 at
400 (`camera_pose`). Image axes: right = robot's right
(−y), down = towards the robot (−x). Depth is metric z-depth, z = far·near / (far − (far − near)·d), NaN where
a ray hits nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lpmtool.observation import Camera, Observation
from lpmtool.rotations import quaternion_matrix
from lpmtool.world import meshes, textures
from lpmtool.world.catalogue import Kind, catalogue
from lpmtool.world.ground_truth import MIN_VISIBLE_PIXELS, GroundTruth, TrueObject, region_of
from lpmtool.world.spec import ObjectSpec, SceneSpec

RENDER_VERSION = "2"  # bump when the scene building, camera or lighting changes (invalidates cached renders)
WIDTH, HEIGHT = 640, 480
NEAR, FAR = 0.1, 8.0
CAMERA_BACK = 0.2  # m behind the table's near edge
CAMERA_HEIGHT = 0.7  # m above the table top
REFERENCE_TABLE = (0.7, 1.0)  # the camera distances above are for this table; bigger tables scale them
FOV_MARGIN = 1.06
#: table scale (its side over the reference table's) of the 100-object world (`generate.table_for`): beyond it
#: the frame grows by the same factor as the table's side, so objects keep their pixels
LARGE_TABLE_SCALE = 2.0
DROP = 0.004  # objects are released this far above the table
TIME_STEP = 1.0 / 240.0
SETTLE_STEPS = 240
SOLVER_ITERATIONS = 50
LIGHT = {"lightDirection": [-0.45, 0.25, 1.0], "lightColor": [1.0, 1.0, 1.0], "lightDistance": 3.0,
         "shadow": 0, "lightAmbientCoeff": 0.58, "lightDiffuseCoeff": 0.42, "lightSpecularCoeff": 0.04}


def object_mesh(kind: Kind, scale: float) -> meshes.Mesh:
    """The visual mesh of a catalogue kind at `scale`."""
    size = np.asarray(kind.size) * scale
    if kind.shape == "box":
        return meshes.box_mesh(size)
    if kind.shape == "sphere":
        return meshes.sphere_mesh(float(size[0]))
    if kind.shape == "revolution":
        return meshes.lathe_mesh(meshes.cylinder_profile(kind.params["profile"]), size,
                                 section_power=float(kind.params.get("section_power", 2.0)))
    if kind.shape == "gear":
        return meshes.gear_mesh(size, int(kind.params["teeth"]), float(kind.params["tooth_depth"]))
    if kind.shape == "cup":
        return meshes.cup_mesh(size, float(kind.params["wall"]) * scale)
    raise ValueError(f"catalogue: unknown shape {kind.shape!r} of kind {kind.name!r}")


@dataclass(frozen=True)
class CameraPose:
    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    fov_deg: float  # vertical
    width: int = WIDTH  # pixels of the frame
    height: int = HEIGHT


def camera_pose(table_size: tuple[float, float]) -> CameraPose:
    """Head camera for a table of `table_size` (x, y): behind the near edge, looking at the centre, with a
    640×480 frame up to the 100-object table and more pixels (same aspect) in proportion to a larger table's
    side."""
    scale = max(1.0, table_size[0] / REFERENCE_TABLE[0], table_size[1] / REFERENCE_TABLE[1])
    grow = max(1.0, scale / LARGE_TABLE_SCALE)
    width, height = (int(2 * round(v * grow / 2)) for v in (WIDTH, HEIGHT))  # (even sizes)
    eye = np.array([-table_size[0] / 2 - CAMERA_BACK * scale, 0.0, CAMERA_HEIGHT * scale])
    target = np.zeros(3)
    view = _look_at(eye, target)
    hx, hy = table_size[0] / 2, table_size[1] / 2
    corners = np.array([[sx * hx, sy * hy, 0.0, 1.0] for sx in (-1, 1) for sy in (-1, 1)])
    cam = (view @ corners.T).T
    aspect = WIDTH / HEIGHT
    need = max(np.max(np.abs(cam[:, 1] / cam[:, 2])), np.max(np.abs(cam[:, 0] / cam[:, 2])) / aspect)
    fov = math.degrees(2 * math.atan(need * FOV_MARGIN))
    return CameraPose(eye=tuple(eye), target=tuple(target), fov_deg=fov, width=width, height=height)


def _look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """World → camera (OpenCV axes: x right, y down, z forward) for a camera at `eye` looking at `target`."""
    forward = target - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    rot = np.stack([right, down, forward])
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = -rot @ eye
    return m


def camera_for(pose: CameraPose) -> Camera:
    """The pinhole camera of `pose`. Principal point measured on TinyRenderer (PyBullet 3.2.7): it samples pixel
    column u at NDC x = 2u/W - 1 and flips rows, so cx = W/2 and cy = H/2 - 1 (back-projected table points then
    lie at z = 0 to about 1 µm; the textbook W/2 - 0.5 leaves a 0.8 mm tilt)."""
    w, h = pose.width, pose.height
    fy = h / (2 * math.tan(math.radians(pose.fov_deg) / 2))
    k = np.array([[fy, 0.0, w / 2], [0.0, fy, h / 2 - 1.0], [0.0, 0.0, 1.0]])
    return Camera(width=w, height=h, intrinsics=k,
                  extrinsics=_look_at(np.asarray(pose.eye), np.asarray(pose.target)), near=NEAR, far=FAR)


def _quat_yaw(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


class _QuietPyBullet:
    """The pybullet module, each of whose functions runs with fd 1 pointed at fd 2 (`lpmtool.native`): PyBullet
    prints its ``b3Warning`` lines (an unreadable texture, a mesh it cannot load) to stdout, which would break
    ``--json``. Constants pass through unchanged."""

    def __init__(self, module: Any) -> None:
        self._module = module

    #: called thousands of times per simulated run and never printing: called directly (a redirection costs
    #: ~20 µs on this machine, the call itself ~1 µs)
    HOT = frozenset({"stepSimulation", "getLinkState", "getLinkStates", "getJointState", "getJointStates",
                     "setJointMotorControl2", "setJointMotorControlArray", "resetJointState",
                     "getBasePositionAndOrientation", "resetBasePositionAndOrientation", "getContactPoints",
                     "getClosestPoints", "calculateInverseKinematics", "getNumJoints", "getJointInfo",
                     "getBaseVelocity", "resetBaseVelocity", "multiplyTransforms", "invertTransform",
                     "getQuaternionFromEuler", "getEulerFromQuaternion", "getMatrixFromQuaternion"})

    def __getattr__(self, name: str) -> Any:
        value = getattr(self._module, name)
        if callable(value) and name not in self.HOT:
            from lpmtool.native import native_output_to_stderr

            native = value

            def quiet(*args: Any, **kwargs: Any) -> Any:
                with native_output_to_stderr():
                    return native(*args, **kwargs)

            quiet.__name__ = name
            value = quiet
        setattr(self, name, value)  # looked up once
        return value


_QUIET: _QuietPyBullet | None = None


def _pybullet():  # noqa: ANN202 - the module
    """pybullet, imported without its "pybullet build time" banner on stderr (it would clutter CLI output), its
    native output kept off stdout (`_QuietPyBullet`)."""
    import os
    import sys

    global _QUIET
    if _QUIET is not None:
        return _QUIET
    if "pybullet" not in sys.modules:
        sys.stderr.flush()
        saved = os.dup(2)
        try:
            with open(os.devnull, "w") as null:
                os.dup2(null.fileno(), 2)
                import pybullet  # noqa: F401
        finally:
            os.dup2(saved, 2)
            os.close(saved)
    _QUIET = _QuietPyBullet(sys.modules["pybullet"])
    return _QUIET


class _Scene:
    """One PyBullet client holding the table, the floor and the spec's objects (closed on exit)."""

    def __init__(self, spec: SceneSpec) -> None:
        pb = _pybullet()
        self.pb = pb
        self.spec = spec
        self.client = pb.connect(pb.DIRECT)
        self.meshes: list[meshes.Mesh] = []
        self.bodies: list[int] = []
        self._textures: dict[tuple[str, str], int] = {}

    def __enter__(self) -> _Scene:
        try:
            self._build()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self.client >= 0:
            self.pb.disconnect(physicsClientId=self.client)
            self.client = -1

    def _build(self) -> None:
        pb, c = self.pb, self.client
        pb.resetSimulation(physicsClientId=c)
        pb.setPhysicsEngineParameter(fixedTimeStep=TIME_STEP, numSolverIterations=SOLVER_ITERATIONS,
                                     deterministicOverlappingPairs=1, physicsClientId=c)
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        cat = catalogue()
        tx, ty = self.spec.table_size
        thick = float(cat.table["thickness"])
        half = [tx / 2, ty / 2, thick / 2]
        table = pb.createMultiBody(
            0, pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c),
            pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=_rgba(cat.table["rgb"]),
                                 physicsClientId=c),
            basePosition=[0, 0, -thick / 2], physicsClientId=c)
        pb.changeDynamics(table, -1, lateralFriction=0.9, physicsClientId=c)
        floor_z = -float(cat.floor["depth_below_table"])
        floor_half = [12.0, 12.0, 0.01]
        pb.createMultiBody(
            0, pb.createCollisionShape(pb.GEOM_BOX, halfExtents=floor_half, physicsClientId=c),
            pb.createVisualShape(pb.GEOM_BOX, halfExtents=floor_half, rgbaColor=_rgba(cat.floor["rgb"]),
                                 physicsClientId=c),
            basePosition=[0, 0, floor_z - 0.01], physicsClientId=c)
        self._add_legs(tx, ty, thick, floor_z)
        for obj in self.spec.objects:
            self._add_object(obj)

    def _add_legs(self, tx: float, ty: float, thick: float, floor_z: float) -> None:
        pb, c = self.pb, self.client
        height = -thick - floor_z
        half = [0.025, 0.025, height / 2]
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=_rgba([90, 80, 70]),
                                   physicsClientId=c)
        for sx in (-1, 1):
            for sy in (-1, 1):
                pb.createMultiBody(0, -1, vis, basePosition=[sx * (tx / 2 - 0.05), sy * (ty / 2 - 0.05),
                                                             floor_z + height / 2], physicsClientId=c)

    def _texture(self, kind: Kind, color: str) -> int:
        key = (kind.name, color)
        if key not in self._textures:
            self._textures[key] = self.pb.loadTexture(str(textures.texture_file(kind, color)),
                                                      physicsClientId=self.client)
        return self._textures[key]

    def _add_object(self, obj: ObjectSpec) -> None:
        pb, c = self.pb, self.client
        kind = obj.kind_entry
        mesh = object_mesh(kind, obj.scale)
        visual = pb.createVisualShape(pb.GEOM_MESH, vertices=mesh.vertices.tolist(),
                                      indices=mesh.indices.ravel().tolist(), uvs=mesh.uvs.tolist(),
                                      normals=mesh.normals.tolist(), physicsClientId=c)
        # Primitive collision shapes: Bullet keeps their margin inside, so objects rest on the table top
        # (a convex hull of the mesh floats ~1 mm above it).
        ext = mesh.extent
        if kind.shape == "sphere":
            collision = pb.createCollisionShape(pb.GEOM_SPHERE, radius=float(ext[0] / 2), physicsClientId=c)
        elif kind.shape == "box" or abs(ext[0] - ext[1]) > 1e-6:
            collision = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=(ext / 2).tolist(), physicsClientId=c)
        else:  # round: cans, gears, cups
            collision = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=float(ext[0] / 2), height=float(ext[2]),
                                                physicsClientId=c)
        z = obj.z if obj.z is not None else float(mesh.extent[2] / 2) + DROP
        quat = obj.orientation if obj.orientation is not None else _quat_yaw(obj.yaw)
        body = pb.createMultiBody(kind.mass, collision, visual, basePosition=[obj.x, obj.y, z],
                                  baseOrientation=quat, physicsClientId=c)
        pb.changeVisualShape(body, -1, textureUniqueId=self._texture(kind, obj.color),
                             rgbaColor=[1, 1, 1, 1], physicsClientId=c)
        pb.changeDynamics(body, -1, lateralFriction=0.8, spinningFriction=0.002,
                          rollingFriction=0.002 if kind.shape == "sphere" else 0.0, physicsClientId=c)
        self.meshes.append(mesh)
        self.bodies.append(body)

    def settle(self) -> None:
        for _ in range(SETTLE_STEPS):
            self.pb.stepSimulation(physicsClientId=self.client)

    def poses(self) -> list[tuple[np.ndarray, tuple[float, float, float, float]]]:
        out = []
        for body in self.bodies:
            pos, quat = self.pb.getBasePositionAndOrientation(body, physicsClientId=self.client)
            out.append((np.asarray(pos, float), tuple(float(q) for q in quat)))
        return out

    def capture(self, pose: CameraPose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """RGB (H, W, 3) uint8, metric depth (H, W) float32 with NaN for no hit, body ids (H, W) int32."""
        pb = self.pb
        view = pb.computeViewMatrix(pose.eye, pose.target, [0, 0, 1], physicsClientId=self.client)
        w, h = pose.width, pose.height
        proj = pb.computeProjectionMatrixFOV(pose.fov_deg, w / h, NEAR, FAR, physicsClientId=self.client)
        _, _, rgba, depth_buffer, seg = pb.getCameraImage(
            w, h, view, proj, renderer=pb.ER_TINY_RENDERER, physicsClientId=self.client, **LIGHT)
        rgb = np.ascontiguousarray(np.asarray(rgba, np.uint8).reshape(h, w, 4)[:, :, :3])
        d = np.asarray(depth_buffer, np.float64).reshape(h, w)
        seg = np.asarray(seg, np.int64).reshape(h, w)
        depth = (FAR * NEAR / (FAR - (FAR - NEAR) * d)).astype(np.float32)
        depth[seg < 0] = np.nan
        body = np.where(seg < 0, -1, seg & ((1 << 24) - 1)).astype(np.int32)
        return rgb, depth, body


def _rgba(rgb: list[int] | tuple[int, ...]) -> list[float]:
    return [rgb[0] / 255, rgb[1] / 255, rgb[2] / 255, 1.0]


def render(spec: SceneSpec) -> tuple[Observation, GroundTruth]:
    """Settle and render `spec`: the observation (for perception) and the ground truth (for evaluation)."""
    pose = camera_pose(spec.table_size)
    with _Scene(spec) as scene:
        scene.settle()
        poses = scene.poses()
        rgb, depth, body_ids = scene.capture(pose)
        bodies = list(scene.bodies)
        mesh_list = list(scene.meshes)
    lut = np.full(max(bodies) + 2, -1, np.int32)
    lut[np.asarray(bodies)] = np.arange(len(bodies), dtype=np.int32)
    mask = np.where(body_ids >= 0, lut[np.clip(body_ids, 0, len(lut) - 1)], -1).astype(np.int32)
    counts = np.bincount(mask[mask >= 0].ravel(), minlength=len(bodies))
    objects = []
    for i, (obj, mesh, (pos, quat)) in enumerate(zip(spec.objects, mesh_list, poses, strict=True)):
        kind = obj.kind_entry
        world = mesh.vertices @ quaternion_matrix(quat).T + pos
        extent = tuple(float(v) for v in mesh.extent)
        objects.append(TrueObject(
            id=obj.id, kind=obj.kind, label=kind.label, color=obj.color, geometry=kind.geometry,
            position=tuple(float(v) for v in pos), orientation=quat, extent=extent,
            aabb=(tuple(float(v) for v in world.min(axis=0)), tuple(float(v) for v in world.max(axis=0))),
            volume=float(np.prod(extent)), region=region_of(float(pos[1]), spec.table_size[1]),
            visible_pixels=int(counts[i]), occluded=bool(counts[i] < MIN_VISIBLE_PIXELS)))
    observation = Observation(scene_id=spec.id, rgb=rgb, depth=depth, camera=camera_for(pose))
    return observation, GroundTruth(scene_id=spec.id, instance_mask=mask, objects=objects)
