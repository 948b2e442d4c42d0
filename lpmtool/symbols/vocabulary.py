"""The property vocabularies shared by the symbol spaces, perception and the corpus (eq. 13). One place only."""

from __future__ import annotations

COLORS: tuple[str, ...] = ("red", "green", "blue", "white", "yellow", "orange")
GEOMETRIES: tuple[str, ...] = ("sphere", "cylinder", "cuboid")
LABELS: tuple[str, ...] = (
    "crackers_box", "chips_can", "pudding_box", "master_chef_can",
    "bleach_cleanser", "soccer_ball", "mustard_sauce_bottle", "sugar_packet",
)
BBOXES: tuple[str, ...] = ("non_oriented", "oriented")
REGIONS: tuple[str, ...] = ("left", "right", "center")
POSES: tuple[str, ...] = ("3dof", "6dof")
RELATIONS: tuple[str, ...] = (
    "leftmost", "rightmost", "nearest", "farthest", "biggest", "smallest", "largest", "closest",
    "near", "in", "on",
)
#: The label detector's extra class for objects that are none of the 8 YCB classes (gears, blocks, balls, cups).
OTHER_LABEL = "other"
