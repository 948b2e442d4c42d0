"""A hand-built ground truth for the corpus tests (the TrueObject fields of docs/CONTRACTS.md; no rendering)."""

from __future__ import annotations

from dataclasses import dataclass

SIZES = {"cube": (0.05, 0.05, 0.05), "gear": (0.08, 0.08, 0.03), "cup": (0.07, 0.07, 0.09),
         "ball": (0.06, 0.06, 0.06), "crackers_box": (0.16, 0.21, 0.06), "soccer_ball": (0.14, 0.14, 0.14),
         "master_chef_can": (0.102, 0.102, 0.139), "chips_can": (0.075, 0.075, 0.25),
         "mustard_sauce_bottle": (0.095, 0.058, 0.19), "pudding_box": (0.089, 0.11, 0.035),
         "sugar_packet": (0.089, 0.1, 0.02), "bleach_cleanser": (0.098, 0.065, 0.25)}
GEOMETRY = {"cube": "cuboid", "gear": "cylinder", "cup": "cylinder", "ball": "sphere", "crackers_box": "cuboid",
            "soccer_ball": "sphere", "master_chef_can": "cylinder", "chips_can": "cylinder",
            "mustard_sauce_bottle": "cylinder", "pudding_box": "cuboid", "sugar_packet": "cuboid",
            "bleach_cleanser": "cylinder"}
LABELED = {"crackers_box", "soccer_ball", "master_chef_can", "chips_can", "mustard_sauce_bottle", "pudding_box",
           "sugar_packet", "bleach_cleanser"}


@dataclass(frozen=True)
class Obj:
    id: str
    kind: str
    label: str | None
    color: str
    geometry: str
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    extent: tuple[float, float, float]
    aabb: tuple[tuple[float, float, float], tuple[float, float, float]]
    volume: float
    region: str
    visible_pixels: int = 2000
    occluded: bool = False


def obj(oid: str, kind: str, color: str, x: float, y: float, scale: float = 1.0, z0: float = 0.0) -> Obj:
    ext = tuple(s * scale for s in SIZES[kind])
    pos = (x, y, z0 + ext[2] / 2)
    aabb = (tuple(p - e / 2 for p, e in zip(pos, ext, strict=True)), tuple(p + e / 2 for p, e in zip(pos, ext, strict=True)))
    region = "left" if y > 1 / 6 else "right" if y < -1 / 6 else "center"
    return Obj(oid, kind, kind if kind in LABELED else None, color, GEOMETRY[kind], pos, (0, 0, 0, 1), ext, aabb,
               ext[0] * ext[1] * ext[2], region)


#: A table with (robot's view) on the left: a blue gear, a blue cube, a red ball; in the middle: a crackers box,
#: a green cup next to it, a second (smaller) blue gear; on the right: a red cube, a yellow cube, a soccer ball.
FIXTURE = [
    obj("o1", "gear", "blue", 0.10, 0.40),
    obj("o2", "cube", "blue", -0.15, 0.30),
    obj("o3", "ball", "red", 0.15, 0.30),
    obj("o4", "crackers_box", "red", 0.05, 0.00),
    obj("o5", "cup", "green", 0.05, -0.12),
    obj("o6", "gear", "blue", -0.20, 0.05, scale=0.7),
    obj("o7", "cube", "red", 0.15, -0.30, scale=1.4),
    obj("o8", "cube", "yellow", -0.15, -0.40),
    obj("o9", "soccer_ball", "white", 0.25, -0.35),
]
