"""A Franka Panda (``pybullet_data/franka_panda/panda.urdf``) with a suction cup, carrying out a plan in PyBullet.

The table is the scene's own: the same building, physics settings and 240 settling steps as the render, so the
objects start where the camera saw them. The built scene, with the robot loaded, is saved (`pybullet.saveState`)
and kept for the next run on the same scene, which restores it: the same start as a fresh build, without the
cost of building (most of a run's time). The arm stands on a mobile base behind the table's near edge: a
fixed Panda there cannot reach both the near and the far edge of the 0.7 × 1.0 m table with the tool pointing
down (measured: 2–9 cm IK errors), so before each reach the base drives (in 1 cm steps, the held object
following) to `REACH` behind the target, along the table edge.

Why suction, not the parallel gripper: the Panda's fingers open 8 cm, and the crackers box (16 × 21 cm), the
sugar packet, the soccer ball (14 cm) and the master chef can (10.2 cm) are wider; a top-down suction cup
takes every catalogue object by the top face the camera sees, which is also what the perceived box gives
best. The cup sits at the end of a `ROD_LENGTH` rod held between the closed fingertips, so that the 21 cm wide
hand stays above the neighbours of a small object; it seals on whatever body is within `SEAL_DISTANCE` of the
rod's end (the simulator's contact query: it is physics, not planning) and holds it by a fixed constraint;
lifting needs the seal to be on an object, not on the table. Lowering a held object stops at the first touch
of another one (checked every physics step, so it stops before it pushes). The arm is kinematic (joints set
each physics step along a joint-space interpolation between IK solutions): exact and fast; what it touches is
pushed. At home, before the first drive, the tool is outside the table.

The arm reads nothing but the plan; `Run.snapshots` records every body's pose at the checkpoints (start,
after each lift, end) for the judge, who compares them with the ground truth afterwards.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from lpmtool.execute.plan import APPROACH, LIFT, ROD_LENGTH, Step

TIME_STEP = 1.0 / 240.0
HOME = (0.0, -0.4, 0.0, -2.4, 0.0, 2.0, 0.785)
BASE_START = [-0.8, 0.0, 0.0]  # the tool starts (at home) outside the table: nothing to hit before it rises
ARM_JOINTS = tuple(range(7))
FINGERS = (9, 10)
TIP_LINK = 11  # panda_grasptarget; the fingertips are 7 mm further along the tool axis
ROD_RADIUS = 0.012
REACH = 0.55  # m the base stands behind (in -x) the point it reaches for
REACH_HIGH = 0.40  # m: ... when the tool is to work at HIGH or above
HIGH = 0.45  # m (measured: 0.55 m ahead, the tool falls 1.4 cm short 0.50 m up, 5 cm at 0.55 m; 0.35-0.45 m
# ahead, under 5 mm up to 0.55 m)
BASE_X_MAX = -0.45  # m: the base never goes under the table (near edge at x = -0.35, base radius ~0.1 m)
SEAL_DISTANCE = 0.012  # m between a fingertip and a surface for the suction cup to seal
STEP_CM = 0.02  # m between the waypoints of a straight tool motion
SUBSTEPS = 4  # physics steps per waypoint (2 cm in 1/60 s: 1.2 m/s at most)
IK_ROUNDS = 4
SETTLE_AFTER_RELEASE = 240  # physics steps at most after a release (fewer once every object is still)
BASE_STEP = 0.01  # m the mobile base drives per physics step (2.4 m/s)
STILL_SPEED = 0.005  # m/s: an object slower than this (and turning slower than 0.05 rad/s) is still
TOUCH_LOW_ENOUGH = 0.02  # m above the release point: touching a neighbour lower than this is fine
MAX_RETRIES = 5  # further release points tried when the held object touches something on the way down
TOUCH_MARGIN = 0.02  # m: an alternative release point keeps the held radius plus this from every touched point
TRAVEL_HEIGHT = 0.30  # m: the empty tool travels above every catalogue object (the tallest is 0.25 m)
FRAME_EVERY = 16  # simulation steps between GIF frames
FRAME_SIZE = (256, 192)


@dataclass
class Run:
    """What happened: per step an outcome, the poses of every scene body at the checkpoints, frames."""

    outcomes: list[dict] = field(default_factory=list)
    snapshots: dict[str, list[tuple[np.ndarray, np.ndarray]]] = field(default_factory=dict)  # name -> per body
    frames: list[np.ndarray] = field(default_factory=list)
    steps: int = 0
    seconds: float = 0.0


class _Workspace:
    """A scene built and settled, with the Panda and the suction rod loaded, and its state saved: every run
    starts from `restore()`, so a run on a scene kept from the previous one starts exactly as on a fresh
    build (the build, 240 settling steps and the robot's URDF are most of a run's cost)."""

    def __init__(self, spec) -> None:
        import pybullet_data

        from lpmtool.world.render import _Scene

        self.scene = _Scene(spec).__enter__()
        self.scene.settle()
        self.pb, self.client = self.scene.pb, self.scene.client
        pb, c = self.pb, self.client
        pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
        self.robot = pb.loadURDF("franka_panda/panda.urdf", BASE_START, useFixedBase=True, physicsClientId=c)
        # Bullet's base pose is the base link's inertial frame (5 cm above the URDF origin as loaded); the base
        # drives with it at the table's height, the URDF origin 5 cm below (where the reach was measured)
        self.base_start = list(BASE_START)
        # the suction rod: a kinematic body that follows the tool every step (it collides with the scene)
        self.rod = pb.createMultiBody(
            0, pb.createCollisionShape(pb.GEOM_CYLINDER, radius=ROD_RADIUS, height=ROD_LENGTH, physicsClientId=c),
            pb.createVisualShape(pb.GEOM_CYLINDER, radius=ROD_RADIUS, length=ROD_LENGTH,
                                 rgbaColor=[0.25, 0.25, 0.28, 1], physicsClientId=c), physicsClientId=c)
        for link in range(-1, pb.getNumJoints(self.robot, physicsClientId=c)):
            pb.setCollisionFilterPair(self.rod, self.robot, -1, link, 0, physicsClientId=c)
        self._set_robot()
        self.state = pb.saveState(physicsClientId=c)

    def _set_robot(self) -> None:
        pb, c = self.pb, self.client
        pb.resetBasePositionAndOrientation(self.robot, self.base_start, [0, 0, 0, 1], physicsClientId=c)
        for j, q in zip(ARM_JOINTS, HOME, strict=True):
            pb.resetJointState(self.robot, j, q, physicsClientId=c)
        for j in FINGERS:  # closed fingertips: the suction cup
            pb.resetJointState(self.robot, j, 0.0, physicsClientId=c)
            pb.setJointMotorControl2(self.robot, j, pb.POSITION_CONTROL, targetPosition=0.0, force=50,
                                     physicsClientId=c)

    def restore(self) -> None:
        """Every body back where the settled scene had it, the arm at home."""
        self.pb.restoreState(self.state, physicsClientId=self.client)
        self._set_robot()

    def close(self) -> None:
        self.scene.close()


_kept: list[tuple[str, _Workspace]] = []  # the last scene's workspace (runs of one scene follow each other)


def _workspace(spec) -> _Workspace:
    key = repr(spec)
    if _kept and _kept[0][0] == key:
        return _kept[0][1]
    while _kept:
        _kept.pop()[1].close()
    workspace = _Workspace(spec)
    _kept.append((key, workspace))
    return workspace


class Arm:
    """The scene of `spec` with the Panda beside it; `run(plan)` executes the steps. Close it (or use `with`).

    The built scene is kept for the next `Arm` of the same spec and restored to its settled state then."""

    def __init__(self, spec, *, record_frames: bool = False, frame_steps: set[int] | None = None) -> None:
        self.workspace = _workspace(spec)
        self.workspace.restore()
        self.scene, self.robot, self.rod = self.workspace.scene, self.workspace.robot, self.workspace.rod
        self.pb, self.client = self.scene.pb, self.scene.client
        self.base = np.array(self.workspace.base_start, float)
        self._hold(list(HOME))
        self.down = self.pb.getQuaternionFromEuler([np.pi, 0.0, 0.0])
        self._place_rod()
        self.record_frames = record_frames or bool(frame_steps)
        self.frame_steps = frame_steps  # record at these physics steps only (else every `FRAME_EVERY`)
        self.bodies = list(self.scene.bodies)
        self.grip: tuple[int, int] | None = None  # (constraint id, body)
        self.run_state = Run()

    def close(self) -> None:
        """Let go of a held object; the scene stays built for the next run (`_workspace`)."""
        self._release()

    def __enter__(self) -> Arm:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- low level ----------------------------------------------------------------------------------------
    def _hold(self, q: list[float]) -> None:
        self.pb.setJointMotorControlArray(self.robot, list(ARM_JOINTS), self.pb.POSITION_CONTROL, targetPositions=q,
                                          forces=[240.0] * 7, positionGains=[0.08] * 7, physicsClientId=self.client)

    def _step(self, n: int = 1) -> None:
        for _ in range(n):
            self.pb.stepSimulation(physicsClientId=self.client)
            self.run_state.steps += 1
            n = self.run_state.steps
            if self.record_frames and (n in self.frame_steps if self.frame_steps else n % FRAME_EVERY == 0):
                self.run_state.frames.append(self._frame())

    def _settle(self, most: int, least: int = 40) -> None:
        """Step until every scene object is still (checked every 10 steps, after `least`), `most` at most."""
        pb, c = self.pb, self.client
        for done in range(10, most + 1, 10):
            self._step(10)
            if done >= least and all(np.linalg.norm(v) < STILL_SPEED and np.linalg.norm(w) < 10 * STILL_SPEED
                                  for v, w in (pb.getBaseVelocity(b, physicsClientId=c) for b in self.bodies)):
                return

    def _tool_frame(self) -> tuple[np.ndarray, np.ndarray]:
        link = self.pb.getLinkState(self.robot, TIP_LINK, computeForwardKinematics=1, physicsClientId=self.client)
        rot = np.asarray(self.pb.getMatrixFromQuaternion(link[5]), float).reshape(3, 3)
        return np.asarray(link[4], float), rot

    def tip(self) -> np.ndarray:
        """The suction cup: the end of the rod."""
        pos, rot = self._tool_frame()
        return pos + rot[:, 2] * ROD_LENGTH

    def _place_rod(self) -> None:
        link = self.pb.getLinkState(self.robot, TIP_LINK, computeForwardKinematics=1, physicsClientId=self.client)
        rot = np.asarray(self.pb.getMatrixFromQuaternion(link[5]), float).reshape(3, 3)
        centre = np.asarray(link[4], float) + rot[:, 2] * ROD_LENGTH / 2
        self.pb.resetBasePositionAndOrientation(self.rod, centre.tolist(), link[5], physicsClientId=self.client)

    def _joints(self) -> list[float]:
        return [s[0] for s in self.pb.getJointStates(self.robot, list(ARM_JOINTS), physicsClientId=self.client)]

    def _ik(self, target: np.ndarray) -> list[float]:
        down = np.asarray(self.pb.getMatrixFromQuaternion(self.down), float).reshape(3, 3)[:, 2]
        goal = (np.asarray(target) - down * ROD_LENGTH).tolist()
        q = self.pb.calculateInverseKinematics(self.robot, TIP_LINK, goal, self.down, maxNumIterations=100,
                                               residualThreshold=1e-5, physicsClientId=self.client)
        return list(q[:7])

    def _set_joints(self, q: list[float]) -> None:
        for j, v in zip(ARM_JOINTS, q, strict=True):
            self.pb.resetJointState(self.robot, j, v, physicsClientId=self.client)
        self._hold(q)
        self._place_rod()

    def _solve(self, target: np.ndarray) -> list[float]:
        """IK for the tool at `target`, pointing down. calculateInverseKinematics starts from the current joint
        state, so asking again from its own answer converges where one call does not (far reaches)."""
        saved = self._joints()
        q = saved
        for _ in range(IK_ROUNDS):
            q = self._ik(target)
            self._set_joints(q)
            if np.linalg.norm(self.tip() - target) < 0.001:
                break
        self._set_joints(saved)
        return q

    def _move_tip(self, target: np.ndarray, stop=None) -> tuple[float, bool]:
        """Move the tool to `target`: joint-space interpolation, the joints set kinematically each physics step
        (the arm is stiff and exact; objects it touches are pushed by the contacts); the final error, and
        whether `stop()` (asked after every physics step) ended the motion early."""
        start = np.asarray(self._joints())
        goal = np.asarray(self._solve(target))
        for i in range(1, SUBSTEPS + 1):
            self._set_joints(list(start + (goal - start) * i / SUBSTEPS))
            self._step()
            if stop is not None and stop():
                return float(np.linalg.norm(self.tip() - target)), True
        return float(np.linalg.norm(self.tip() - target)), False

    def line(self, target: np.ndarray, stop=None, *, every_step: bool = False) -> tuple[float, bool]:
        """Straight tool motion to `target` in `STEP_CM` waypoints; `stop()` True ends it early (asked after
        each waypoint, or after each physics step with `every_step`: a touch stops before it pushes)."""
        start = self.tip()
        n = max(1, int(np.ceil(np.linalg.norm(target - start) / STEP_CM)))
        err = float(np.linalg.norm(target - start))
        for i in range(1, n + 1):
            err, stopped = self._move_tip(start + (target - start) * i / n, stop if every_step else None)
            if stopped or (stop is not None and not every_step and stop()):
                return err, True
        return err, False

    def drive_base(self, xy: np.ndarray, height: float = 0.0, *, keep_tool: bool = False) -> None:
        """Drive the mobile base to stand `REACH` behind `xy` (`REACH_HIGH` when the tool is to work at `height`
        `HIGH` or more: the Panda pointing down falls centimetres short of high points at full reach). The held
        object moves with the arm, or with `keep_tool` the arm holds the tool where it is."""
        reach = REACH_HIGH if height >= HIGH else REACH
        goal = np.array([min(BASE_X_MAX, float(xy[0]) - reach), float(np.clip(xy[1], -0.6, 0.6)), float(self.base[2])])
        delta = goal - self.base
        n = int(np.ceil(np.linalg.norm(delta) / BASE_STEP))
        hold = self.tip() if keep_tool else None
        for _ in range(n):
            self.base = self.base + delta / n
            self.pb.resetBasePositionAndOrientation(self.robot, self.base.tolist(), [0, 0, 0, 1],
                                                    physicsClientId=self.client)
            if hold is not None:
                self._set_joints(self._solve(hold))
            self._place_rod()
            self._step()

    def _rise(self, clearance: float) -> None:
        """Up to `clearance` where the tool is (the base first stepping closer, the tool held, for a high one)."""
        tip = self.tip()
        if clearance >= HIGH:
            self.drive_base(tip[:2], clearance, keep_tool=True)
        self.line(np.array([tip[0], tip[1], max(tip[2], clearance)]))

    def _sealed_body(self) -> int | None:
        """The scene body the suction cup (the rod's lower end) touches within `SEAL_DISTANCE`; None if only
        air or the table."""
        tip = self.tip()
        best, best_d = None, SEAL_DISTANCE
        for body in self.bodies:
            for p in self.pb.getClosestPoints(self.rod, body, SEAL_DISTANCE, physicsClientId=self.client):
                near_cup = np.linalg.norm(np.asarray(p[5]) - tip) < ROD_RADIUS + SEAL_DISTANCE
                if near_cup and p[8] < best_d:
                    best, best_d = body, p[8]
        return best

    def _attach(self, body: int) -> None:
        pb, c = self.pb, self.client
        link = pb.getLinkState(self.robot, TIP_LINK, computeForwardKinematics=1, physicsClientId=c)
        tip_pos, tip_orn = link[4], link[5]
        body_pos, body_orn = pb.getBasePositionAndOrientation(body, physicsClientId=c)
        inv_pos, inv_orn = pb.invertTransform(tip_pos, tip_orn)
        rel_pos, rel_orn = pb.multiplyTransforms(inv_pos, inv_orn, body_pos, body_orn)
        cid = pb.createConstraint(self.robot, TIP_LINK, body, -1, pb.JOINT_FIXED, [0, 0, 0], rel_pos, [0, 0, 0],
                                  parentFrameOrientation=rel_orn, physicsClientId=c)
        pb.changeConstraint(cid, maxForce=300, physicsClientId=c)
        self.grip = (cid, body)

    def _release(self) -> None:
        if self.grip is not None:
            self.pb.removeConstraint(self.grip[0], physicsClientId=self.client)
            self.grip = None

    def snapshot(self, name: str) -> None:
        self.run_state.snapshots[name] = [
            tuple(np.asarray(v, float) for v in self.pb.getAABB(b, physicsClientId=self.client)) for b in self.bodies]

    def _frame(self) -> np.ndarray:
        pb = self.pb
        w, h = FRAME_SIZE
        view = pb.computeViewMatrix([-1.05, -0.75, 0.85], [-0.05, 0.0, 0.05], [0, 0, 1], physicsClientId=self.client)
        proj = pb.computeProjectionMatrixFOV(55, w / h, 0.1, 6.0, physicsClientId=self.client)
        _, _, rgba, _, _ = pb.getCameraImage(w, h, view, proj, renderer=pb.ER_TINY_RENDERER,
                                             physicsClientId=self.client)
        return np.asarray(rgba, np.uint8).reshape(h, w, 4)[:, :, :3].copy()

    # -- the steps ----------------------------------------------------------------------------------------
    def travel(self, goal: np.ndarray, clearance: float) -> float:
        """Rise to `clearance` (tool height), drive the base, move over `goal` and go down to it; the error."""
        self._rise(clearance)
        self.drive_base(goal[:2], clearance)
        self.line(np.array([goal[0], goal[1], max(clearance, goal[2])]))
        err, _ = self.line(goal)
        return err

    def _touching(self) -> bool:
        """Whether the held object is in contact with another scene object (the table does not count)."""
        if self.grip is None:
            return False
        held = self.grip[1]
        return any(p[2] in self._others(held) for p in self.pb.getContactPoints(bodyA=held,
                                                                                 physicsClientId=self.client))

    def _others(self, held: int) -> set[int]:
        return {b for b in self.bodies if b != held}

    def _lower(self, target: np.ndarray, clearance: float) -> tuple[float, bool]:
        """Travel over `target` at `clearance` and lower to it, stopping if the held object touches something."""
        self._rise(clearance)
        self.drive_base(target[:2], clearance)
        self.line(np.array([target[0], target[1], max(clearance, target[2])]))
        return self.line(target, stop=self._touching, every_step=True)

    def pick(self, step: Step) -> dict:
        grasp = np.asarray(step.grasp, float)
        above = grasp + [0.0, 0.0, APPROACH]
        self.down = self.pb.getQuaternionFromEuler([np.pi, 0.0, step.tool_yaw])
        err = self.travel(above, TRAVEL_HEIGHT)
        if err > 0.02:
            return {"step": "pick", "referent": step.referent, "ok": False,
                    "reason": f"the arm cannot reach above {step.referent} (tool {err * 100:.1f} cm off)"}
        _, sealed = self.line(grasp - [0.0, 0.0, 0.03], stop=lambda: self._sealed_body() is not None)
        body = self._sealed_body()
        if not sealed or body is None:
            self.line(above)
            return {"step": "pick", "referent": step.referent, "ok": False,
                    "reason": f"grasp failed: the suction cup found no object at the top of {step.referent} "
                              f"(went down to {self.tip()[2]:.3f} m)"}
        self._attach(body)
        self._step(20)
        self.line(self.tip() + [0.0, 0.0, LIFT])
        self._settle(60, least=20)
        return {"step": "pick", "referent": step.referent, "ok": True, "body": body}

    def _touch_points(self) -> list[np.ndarray]:
        """Where the held object touches other scene objects (points on them, table frame)."""
        held = self.grip[1]
        return [np.asarray(p[6], float) for p in self.pb.getContactPoints(bodyA=held, physicsClientId=self.client)
                if p[2] in self._others(held)]

    def place(self, step: Step) -> dict:
        """Carry the held object to the release point and let go. Lowering stops at the first touch of
        another object; one well above the release point (an object the world model does not hold, as in an
        adaptive Υ*) sends the arm up and on to the next alternative that keeps clear of every point touched
        so far (`MAX_RETRIES` at most); when every spot touches, the object is released at the spot where it
        touched lowest."""
        if self.grip is None:
            return {"step": "place", "referent": step.referent, "ok": False, "reason": "nothing is held"}
        clearance = step.carry_height or TRAVEL_HEIGHT
        queue = [(np.asarray(step.target, float), step.tool_yaw)] + [(np.asarray(p, float), y)
                                                                     for p, y in step.alternatives]
        touches: list[np.ndarray] = []  # xy of everything touched so far
        tried: list[tuple[float, np.ndarray, float]] = []  # (touch height above the release, target, yaw)
        retries, err, placed = 0, 0.0, False
        while queue and retries <= MAX_RETRIES:
            target, yaw = queue.pop(0)
            if any(np.linalg.norm(target[:2] - t) < step.held_radius + TOUCH_MARGIN for t in touches):
                continue  # this spot would land on something already touched
            self.down = self.pb.getQuaternionFromEuler([np.pi, 0.0, yaw])
            err, touched = self._lower(target, clearance)
            above = self.tip()[2] - target[2]
            if not touched or above < TOUCH_LOW_ENOUGH or not step.alternatives:
                err = 0.0 if touched else err  # touching down on a neighbour's foot, or on the landmark (on, in)
                placed = True
                break
            touches += [p[:2] for p in self._touch_points()]
            tried.append((above, target, yaw))
            retries += 1
            self._rise(clearance)
        if not placed:  # every spot touched something: the one that touched lowest, released where it touches
            _, target, yaw = min(tried, key=lambda t: t[0])
            self.down = self.pb.getQuaternionFromEuler([np.pi, 0.0, yaw])
            err, touched = self._lower(target, clearance)
            err = 0.0 if touched else err
        self._step(20)
        self._release()
        self.line(self.tip() + [0.0, 0.0, APPROACH])
        self._settle(SETTLE_AFTER_RELEASE)
        out = {"step": "place", "referent": step.referent, "ok": err < 0.02, "retries": retries}
        if err >= 0.02:
            out["reason"] = f"the arm could not reach the release point (tool {err * 100:.1f} cm off)"
        return out

    def run(self, steps: list[Step]) -> Run:
        """Carry out `steps`; a step that fails ends the run (later steps depend on it)."""
        started = time.perf_counter()
        self.snapshot("start")
        for i, step in enumerate(steps):
            outcome = self.pick(step) if step.action == "pick" else self.place(step)
            outcome["constraint"] = step.constraint
            self.run_state.outcomes.append(outcome)
            self.snapshot(f"after:{i}")
            if not outcome["ok"]:
                break
        self._settle(60, least=20)  # a picked object stays held, lifted
        self.snapshot("end")
        self.run_state.seconds = time.perf_counter() - started
        return self.run_state
