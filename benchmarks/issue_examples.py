"""The grounding-semantics issue's examples on the production models, in both modes, against their right answers.

Runs every example of `tests/test_grounding_semantics.py` (EXAMPLES, the issue's own instructions) through
`lpmtool.grounder.Grounder` with the models in models/ (the test uses a CI-sized chain instead), plus the "red
gear" case found in a user trial, and prints each miss and the count right. The right answer is the gold
annotator's on the scene's ground truth (constraints in true ids, or ``nothing`` / ``ambiguous``).

    .venv/bin/python benchmarks/issue_examples.py
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import test_grounding_semantics as examples  # noqa: E402

from lpmtool.grounder import Grounder  # noqa: E402

EXTRA = [("scene05", "pick up the red gear"),  # adaptive once took the red cube for it
         # the LPM's features 7 inferred no symbol for these (the pose alone, on objects nothing identifies)
         ("scene01", "pick up all the objects"), ("scene03", "put the yellow cube near the biggest object")]


def run(grounder: Grounder, cases, gold=examples._gold) -> tuple[int, int]:  # noqa: ANN001
    """Ground each (scene, text) of `cases` in both modes; print each miss against `gold`; (right, total).
    A case whose gold raises `BadInput` (words the guide gives no meaning in that scene) is skipped."""
    from lpmtool.errors import BadInput

    right = total = 0
    for scene, text in cases:
        try:
            status, constraints = gold(scene, text)
        except BadInput:
            continue
        for complete in (False, True):
            r = grounder.ground(scene, text, complete=complete, true_ids=examples.TRUE_IDS)
            ok = r.status == status and sorted(examples._true(r)) == sorted(constraints)
            right += ok
            total += 1
            if not ok:
                print(f"miss {scene} {r.mode:8} {text!r}: {r.status} {sorted(examples._true(r))} "
                      f"{r.message or ''}; right: {status} {sorted(constraints)}")
    print(f"{right}/{total} right")
    return right, total


def main() -> None:
    run(Grounder(), examples.EXAMPLES + EXTRA)


if __name__ == "__main__":
    main()
