"""A tiny numpy ray-caster for perception tests: a table, a floor and a few primitives with known answers.

It stands in for the world's renderer so perception tests need neither PyBullet nor ground truth: each test
knows what it placed. Frames follow `lpmtool.observation` (table top z = 0, +x away from the robot, +y left).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lpmtool.observation import Camera, Observation

TABLE_HALF = (0.45, 0.75)  # half extents of the table top in x, y (m)
FLOOR_Z = -0.72


@dataclass
class Prim:
    kind: str  # sphere | cylinder | box
    center: tuple[float, float]  # x, y on the table
    size: tuple[float, ...]  # sphere (r,), cylinder (r, h), box (sx, sy, sz)
    color: tuple[int, int, int]
    yaw: float = 0.0


@dataclass
class SynthScene:
    prims: list[Prim] = field(default_factory=list)
    width: int = 320
    height: int = 240
    eye: tuple[float, float, float] = (-0.75, 0.0, 0.65)
    target: tuple[float, float, float] = (0.05, 0.0, 0.0)
    fov_deg: float = 60.0


def look_at(eye, target) -> np.ndarray:
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    fwd = target - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    rot = np.stack([right, down, fwd])  # rows: camera axes in world
    ext = np.eye(4)
    ext[:3, :3] = rot
    ext[:3, 3] = -rot @ eye
    return ext


@np.errstate(all="ignore")
def render(scene: SynthScene) -> tuple[Observation, np.ndarray]:
    """The observation and an instance mask (−1 = table/floor, i = index into ``scene.prims``)."""
    w, h = scene.width, scene.height
    f = 0.5 * h / np.tan(np.radians(scene.fov_deg) / 2)
    k = np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1.0]])
    ext = look_at(scene.eye, scene.target)
    rot = ext[:3, :3]
    v, u = np.mgrid[0:h, 0:w]
    dirs_cam = np.stack([(u - k[0, 2]) / f, (v - k[1, 2]) / f, np.ones_like(u, float)], -1).reshape(-1, 3)
    dirs = dirs_cam @ rot  # world directions (not unit: z_cam component = 1, so t is camera depth)
    o = np.asarray(scene.eye, float)
    n = len(dirs)
    best_t = np.full(n, np.inf)
    inst = np.full(n, -1, np.int32)
    normal = np.zeros((n, 3))
    color = np.zeros((n, 3))

    def offer(t, idx, nrm, col):
        ok = np.isfinite(t) & (t > 1e-6) & (t < best_t)
        best_t[ok] = t[ok]
        inst[ok] = idx
        normal[ok] = nrm[ok] if np.ndim(nrm) == 2 else nrm
        color[ok] = col

    dz = dirs[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -o[2] / dz
        p = o + t[:, None] * dirs
        on = (np.abs(p[:, 0]) <= TABLE_HALF[0]) & (np.abs(p[:, 1]) <= TABLE_HALF[1])
        offer(np.where(on, t, np.inf), -1, np.array([0, 0, 1.0]), (150, 110, 70))
        t = (FLOOR_Z - o[2]) / dz
        offer(t, -1, np.array([0, 0, 1.0]), (90, 90, 95))
    for i, pr in enumerate(scene.prims):
        if pr.kind == "sphere":
            r = pr.size[0]
            c = np.array([pr.center[0], pr.center[1], r])
            oc = o - c
            a = (dirs * dirs).sum(1)
            b = 2 * dirs @ oc
            cc = oc @ oc - r * r
            disc = b * b - 4 * a * cc
            with np.errstate(invalid="ignore"):
                t = np.where(disc >= 0, (-b - np.sqrt(disc)) / (2 * a), np.inf)
            p = o + t[:, None] * dirs
            offer(t, i, (p - c) / r, pr.color)
        elif pr.kind == "cylinder":
            r, hh = pr.size
            c2 = np.array(pr.center)
            d2, o2 = dirs[:, :2], o[:2] - c2
            a = (d2 * d2).sum(1)
            b = 2 * d2 @ o2
            cc = o2 @ o2 - r * r
            disc = b * b - 4 * a * cc
            with np.errstate(invalid="ignore", divide="ignore"):
                t = np.where(disc >= 0, (-b - np.sqrt(disc)) / (2 * a), np.inf)
                p = o + t[:, None] * dirs
                t = np.where((p[:, 2] >= 0) & (p[:, 2] <= hh), t, np.inf)
                nrm = np.concatenate([(p[:, :2] - c2) / r, np.zeros((n, 1))], 1)
                offer(t, i, nrm, pr.color)
                t = (hh - o[2]) / dz
                p = o + t[:, None] * dirs
                inside = ((p[:, :2] - c2) ** 2).sum(1) <= r * r
                offer(np.where(inside, t, np.inf), i, np.array([0, 0, 1.0]), pr.color)
        else:
            half = np.array(pr.size) / 2
            cz, sz = np.cos(pr.yaw), np.sin(pr.yaw)
            rb = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1.0]])  # box -> world
            cen = np.array([pr.center[0], pr.center[1], half[2]])
            ol = rb.T @ (o - cen)
            dl = dirs @ rb
            with np.errstate(divide="ignore", invalid="ignore"):
                t1 = (-half - ol) / dl
                t2 = (half - ol) / dl
            tmin = np.nanmax(np.minimum(t1, t2), 1)
            tmax = np.nanmin(np.maximum(t1, t2), 1)
            hit = tmax >= np.maximum(tmin, 0)
            t = np.where(hit, tmin, np.inf)
            axis = np.nanargmax(np.minimum(t1, t2), 1)
            pl = ol + t[:, None] * dl
            nl = np.zeros((n, 3))
            nl[np.arange(n), axis] = np.sign(np.take_along_axis(pl, axis[:, None], 1)[:, 0])
            offer(t, i, nl @ rb.T, pr.color)
    light = np.array([-0.4, 0.3, 1.0])
    light /= np.linalg.norm(light)
    shade = 0.55 + 0.45 * np.clip(normal @ light, 0, 1)
    rgb = np.clip(color * shade[:, None], 0, 255).astype(np.uint8).reshape(h, w, 3)
    depth = np.where(np.isfinite(best_t) & (best_t < 5.0), best_t, np.nan).astype(np.float32).reshape(h, w)
    cam = Camera(width=w, height=h, intrinsics=k, extrinsics=ext)
    return Observation(scene_id="synthetic", rgb=rgb, depth=depth, camera=cam), inst.reshape(h, w)


RED, GREEN, BLUE = (200, 30, 30), (30, 170, 40), (30, 50, 200)
YELLOW, WHITE, ORANGE = (230, 210, 30), (235, 235, 235), (240, 130, 20)


def demo_scene() -> SynthScene:
    """Four well-separated objects: a red ball (left), a blue can (centre), a green box (right), a yellow box."""
    return SynthScene(prims=[
        Prim("sphere", (0.05, 0.4), (0.05,), RED),
        Prim("cylinder", (0.1, 0.0), (0.04, 0.12), BLUE),
        Prim("box", (0.0, -0.4), (0.08, 0.12, 0.1), GREEN, yaw=0.4),
        Prim("box", (0.25, 0.15), (0.06, 0.06, 0.06), YELLOW, yaw=0.0),
    ])
