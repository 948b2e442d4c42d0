"""A user's trial: new instructions on the shipped corpus scenes, both modes, against the gold annotator.

26 instructions a new user might type (none is in the corpus; bare "the object" with a modifier, superlatives
over every object, plurals, relative clauses, the YCB names), on 6 corpus scenes, adaptive and complete, with the
production models (`Grounder`). The right answer is the gold annotator's on the scene's ground truth, with the
runtime's precedence when an instruction fails twice over (`lpmtool.reference.resolve`: a phrase that matches
nothing is reported before one that matches several: "put the green cube on the red cube" with two green cubes
and no red one is ``nothing``). Prints each miss and the count right.

    .venv/bin/python benchmarks/user_trial.py [--scenes scene02,scene04]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))

import test_grounding_semantics as examples  # noqa: E402
from issue_examples import run  # noqa: E402

from lpmtool.grounder import Grounder  # noqa: E402

TEXTS = [
    "pick up the biggest object", "pick up the smallest object", "pick up the leftmost object",
    "pick up all the objects on your left", "pick up the nearest ball", "pick up the farthest cup",
    "put the green cube on the red cube", "put the ball in the cup", "pick up all the gears",
    "pick up the blue objects", "pick up the object in the middle", "pick up all the red objects on your right",
    "put the smallest cube near the biggest object", "pick up the white cup and put it near the gear",
    "pick up the red ball that is near the cup", "put the yellow object near the rightmost cup",
    "pick up the cube that is near the leftmost ball", "pick up all the cylinders", "pick up the box",
    "pick up the can", "pick up all the boxes", "pick up the mustard bottle",
    "put the chips can near the soccer ball", "pick up the sugar packet", "pick up the orange object",
    "pick up the leftmost cube and put it on the rightmost cube",
]
SCENES = ("scene02", "scene04", "scene06", "scene07", "scene09", "scene10")


def gold(scene: str, text: str) -> tuple[str, list[str]]:
    """(status, true-id constraints): the annotator's, a phrase matching nothing before one matching several."""
    from lpmtool.corpus.meaning import Description, interpret
    from lpmtool.corpus.resolve import Unresolved, matches, views_of
    from lpmtool.language import parse_phrases
    from lpmtool.world import get_ground_truth

    status, constraints = examples._gold(scene, text)
    if status == "ambiguous":
        views = views_of(get_ground_truth(scene).objects)
        for m in interpret(parse_phrases(text)).values():
            try:
                if isinstance(m, Description) and not matches(m, views):
                    return "nothing", []
            except Unresolved:
                continue
    return status, constraints


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default=",".join(SCENES))
    args = ap.parse_args()
    run(Grounder(), [(scene, text) for scene in args.scenes.split(",") for text in TEXTS], gold)


if __name__ == "__main__":
    main()
