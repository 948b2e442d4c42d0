"""The annotation guide's lexicon and thresholds as data (``corpus/GUIDE.md`` explains each entry).

One place for what a word means to the gold annotator, the generator and the guide: nouns to an object class
(a geometry, a label, or any object), adjectives to colours, superlatives to a measure and a direction,
prepositions to relations, region words to table regions. The thresholds are in metres (world/robot frame,
docs/CONTRACTS.md "Frames").
"""

from __future__ import annotations

from typing import Final

from lpmtool.language.words import NEAR_M, REGIONS  # noqa: F401 - re-exported: part of the lexicon

#: Nouns (one or more NN/NNS words) -> (class kind, value, plural), in the full perceptual space. Class kinds:
#: "geometry" (a gd value: what perception's geometry detector can tell), "label" (an ld value: a YCB class or
#: an object kind), "labels" (a tuple of ld values: "box" is any boxed product), "any" (every object).
#: Nouns name their objects: "cup" is a cup (not a can, a bottle or a gear), "cube"/"block" a cube (not the
#: crackers box), "gear" a gear, "ball" any ball (a sphere: the soccer ball too), "cylinder" any cylinder.
NOUNS: Final[dict[tuple[str, ...], tuple[str, str | tuple[str, ...] | None, bool]]] = {
    ("cube",): ("label", "cube", False),
    ("block",): ("label", "cube", False),
    ("cubes",): ("label", "cube", True),
    ("gear",): ("label", "gear", False),
    ("cup",): ("label", "cup", False),
    ("cups",): ("label", "cup", True),
    ("box",): ("labels", ("crackers_box", "pudding_box"), False),
    ("cylinder",): ("geometry", "cylinder", False),
    ("ball",): ("geometry", "sphere", False),
    ("balls",): ("geometry", "sphere", True),
    ("object",): ("any", None, False),
    ("objects",): ("any", None, True),
    ("crackers", "box"): ("label", "crackers_box", False),
    ("cheezit", "box"): ("label", "crackers_box", False),
    ("chips", "can"): ("label", "chips_can", False),
    ("pudding", "box"): ("label", "pudding_box", False),
    ("master", "chef", "can"): ("label", "master_chef_can", False),
    ("bleach", "cleanser"): ("label", "bleach_cleanser", False),
    ("soccer", "ball"): ("label", "soccer_ball", False),
    ("mustard", "sauce", "bottle"): ("label", "mustard_sauce_bottle", False),
    ("sugar", "packet"): ("label", "sugar_packet", False),
}

#: The paper's 124-symbol space has no kinds among its labels, so there a noun is a geometry class (the rule
#: the first corpus was annotated by) and a bare "box" means nothing.
NOUNS_PAPER: Final[dict[tuple[str, ...], tuple[str, str | tuple[str, ...] | None, bool]]] = {
    **{k: v for k, v in NOUNS.items() if k != ("box",)},
    ("cube",): ("geometry", "cuboid", False),
    ("block",): ("geometry", "cuboid", False),
    ("cubes",): ("geometry", "cuboid", True),
    ("gear",): ("geometry", "cylinder", False),
    ("cup",): ("geometry", "cylinder", False),
    ("cups",): ("geometry", "cylinder", True),
}


#: The extended grammar's nouns (docs/LANGUAGE.md): the plural of every noun, and the bare heads "bottle"
#: (the bleach cleanser or the mustard sauce bottle), "can" (the chips can or the master chef can), "packet"
#: and "cleanser". Kept apart from `NOUNS` so that what the paper's corpus and its generator draw from stays
#: as it was; the annotator's table (`nouns`) holds both.
_BOTTLES = ("bleach_cleanser", "mustard_sauce_bottle")
_CANS = ("chips_can", "master_chef_can")
EXTENDED_NOUNS: Final[dict[tuple[str, ...], tuple[str, str | tuple[str, ...] | None, bool]]] = {
    ("bottle",): ("labels", _BOTTLES, False),
    ("can",): ("labels", _CANS, False),
    ("packet",): ("label", "sugar_packet", False),
    ("cleanser",): ("label", "bleach_cleanser", False),
    ("gears",): ("label", "gear", True),
    ("blocks",): ("label", "cube", True),
    ("boxes",): ("labels", ("crackers_box", "pudding_box"), True),
    ("cylinders",): ("geometry", "cylinder", True),
    ("bottles",): ("labels", _BOTTLES, True),
    ("cans",): ("labels", _CANS, True),
    ("packets",): ("label", "sugar_packet", True),
    ("cleansers",): ("label", "bleach_cleanser", True),
    ("soccer", "balls"): ("label", "soccer_ball", True),
    ("chips", "cans"): ("label", "chips_can", True),
    ("sugar", "packets"): ("label", "sugar_packet", True),
    ("crackers", "boxes"): ("label", "crackers_box", True),
    ("pudding", "boxes"): ("label", "pudding_box", True),
}
#: ... in the paper's space (no kinds among its labels: a gear or a cup is a cylinder, a cube a cuboid).
EXTENDED_NOUNS_PAPER: Final[dict[tuple[str, ...], tuple[str, str | tuple[str, ...] | None, bool]]] = {
    **EXTENDED_NOUNS, ("gears",): ("geometry", "cylinder", True), ("blocks",): ("geometry", "cuboid", True),
}
#: The new plural nouns, and the bare heads, by what the generator's extension cases say (`generated`).
PLURAL_OF: Final[dict[tuple[str, ...], tuple[str, ...]]] = {
    ("gear",): ("gears",), ("block",): ("blocks",), ("cube",): ("cubes",), ("cup",): ("cups",), ("ball",): ("balls",),
    ("box",): ("boxes",), ("cylinder",): ("cylinders",), ("bottle",): ("bottles",), ("can",): ("cans",),
    ("soccer", "ball"): ("soccer", "balls"), ("chips", "can"): ("chips", "cans"),
    ("sugar", "packet"): ("sugar", "packets"), ("crackers", "box"): ("crackers", "boxes"),
    ("pudding", "box"): ("pudding", "boxes"),
}


def nouns(space: str = "full") -> dict[tuple[str, ...], tuple[str, str | tuple[str, ...] | None, bool]]:
    """The noun table of a perceptual space (`NOUNS` or `NOUNS_PAPER`, with the extended grammar's nouns)."""
    return {**NOUNS_PAPER, **EXTENDED_NOUNS_PAPER} if space == "paper" else {**NOUNS, **EXTENDED_NOUNS}


#: The noun a generator uses for an object of each catalogue kind (first = preferred; label kinds by label).
KIND_NOUNS: Final[dict[str, tuple[tuple[str, ...], ...]]] = {
    "cube": (("cube",), ("block",)),
    "gear": (("gear",), ("cylinder",)),
    "cup": (("cup",), ("cylinder",)),
    "ball": (("ball",),),
    "crackers_box": (("crackers", "box"), ("cheezit", "box"), ("box",)),
    "chips_can": (("chips", "can"),),
    "pudding_box": (("pudding", "box"), ("box",)),
    "master_chef_can": (("master", "chef", "can"),),
    "bleach_cleanser": (("bleach", "cleanser"),),
    "soccer_ball": (("soccer", "ball"), ("ball",)),
    "mustard_sauce_bottle": (("mustard", "sauce", "bottle"),),
    "sugar_packet": (("sugar", "packet"),),
}
PLURAL_NOUNS: Final[dict[str, tuple[str, ...]]] = {"cuboid": ("cubes",), "cylinder": ("cups",),
                                                   "sphere": ("balls",), "any": ("objects",)}

#: Region nouns after "your" (PRP NN) or "the" (DT NN) -> rd/region value: `lpmtool.language.words.REGIONS`
#: (the parser needs them too), re-exported here with the rest of the lexicon.

#: Superlatives -> (measure, sign): the referent maximises sign * measure. Measures: "y" (robot's left is +y),
#: "x" (away from the robot is +x), "volume" (box volume). nearest/closest = smallest x.
SUPERLATIVES: Final[dict[str, tuple[str, int]]] = {
    "leftmost": ("y", +1), "rightmost": ("y", -1),
    "nearest": ("x", -1), "closest": ("x", -1), "farthest": ("x", +1),
    "biggest": ("volume", +1), "largest": ("volume", +1), "smallest": ("volume", -1),
}

#: Prepositions -> relation (also the `relation:` task symbol and the place constraint's relation).
RELATIONS: Final[tuple[str, ...]] = ("near", "in", "on")

#: "A near B": the distance between A's and B's centres on the table plane is at most `NEAR_M` (0.16 m;
#: `lpmtool.language.words.NEAR_M`, which the reference semantics name in their messages).
#: "A on B": A's bottom is within this of B's top, and A's centre is over B's footprint.
ON_M: Final[float] = 0.03

#: The generator's safety margins, so that an instruction stays unambiguous under perception's measurement noise
#: (the annotator itself uses the crisp definitions above).
MARGIN_POSITION_M: Final[float] = 0.05   # a positional superlative's winner leads the runner-up by this
MARGIN_VOLUME_RATIO: Final[float] = 1.3  # a size superlative's winner is this many times the runner-up
MARGIN_NEAR_M: Final[float] = 0.05       # no competitor's gap lies within NEAR_M +- this
MARGIN_REGION_M: Final[float] = 0.04     # a region referent's centre is this far inside its third
MIN_VISIBLE_PIXELS: Final[int] = 300     # referents and landmarks show at least this many pixels
