"""The property vocabularies shared by the symbol spaces, perception and the corpus (eq. 13). One place only."""

from __future__ import annotations

COLORS: tuple[str, ...] = ("red", "green", "blue", "white", "yellow", "orange")
GEOMETRIES: tuple[str, ...] = ("sphere", "cylinder", "cuboid")
LABELS: tuple[str, ...] = (
    "crackers_box", "chips_can", "pudding_box", "master_chef_can",
    "bleach_cleanser", "soccer_ball", "mustard_sauce_bottle", "sugar_packet",
)
#: Object kinds that their own nouns name (beyond the paper's 8 YCB labels): "cup" is a cup, not a can, a bottle
#: or a gear; "cube"/"block" a cube, not the crackers box. The label detector learns them like the YCB labels.
KIND_LABELS: tuple[str, ...] = ("cup", "gear", "cube", "ball")
#: The label values of each perceptual space: "full" (160 symbols) and "paper" (the paper's 124).
SPACES: tuple[str, ...] = ("full", "paper")
ALL_LABELS: tuple[str, ...] = LABELS + KIND_LABELS
BBOXES: tuple[str, ...] = ("non_oriented", "oriented")
REGIONS: tuple[str, ...] = ("left", "right", "center")
POSES: tuple[str, ...] = ("3dof", "6dof")
RELATIONS: tuple[str, ...] = (
    "leftmost", "rightmost", "nearest", "farthest", "biggest", "smallest", "largest", "closest",
    "near", "in", "on",
)
#: The label detector's extra class for objects that are none of the space's labels (in the paper's space:
#: gears, blocks, balls and cups).
OTHER_LABEL = "other"


def labels(space: str = "full") -> tuple[str, ...]:
    """The ``ld`` values of a perceptual space."""
    if space not in SPACES:
        raise ValueError(f"unknown perceptual space {space!r} (one of {', '.join(SPACES)})")
    return ALL_LABELS if space == "full" else LABELS


def label_of(label: str | None, kind: str, space: str = "full") -> str:
    """The label value an object of catalogue `kind` (YCB `label` or None) has in a space (or ``other``)."""
    if label is not None:
        return label
    return kind if kind in labels(space) else OTHER_LABEL
