"""The simulated-user dialogue benchmark (`lpmtool.experiments.dialogue`) on the production models.

    nice -n 10 .venv/bin/python benchmarks/dialogue.py [--ambiguous 200] [--unambiguous 200] [--seed 0] [--json]

Prints the table (ambiguous instructions that ended right, questions per instruction; needless questions on
unambiguous ones) and each conversation that ended wrong.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from lpmtool.experiments.dialogue import dialogue_table, run_dialogue  # noqa: E402
from lpmtool.grounder import Grounder  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ambiguous", type=int, default=200)
    ap.add_argument("--unambiguous", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--models", type=Path, default=None)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    res = run_dialogue(Grounder(args.models), ambiguous=args.ambiguous, unambiguous=args.unambiguous,
                       seed=args.seed, progress=lambda m: print(m, file=sys.stderr))
    summary = res.summary()
    if args.json:
        print(json.dumps({"summary": summary, "dialogues": [d.__dict__ for d in res.dialogues]}))
        return
    for d in res.dialogues:
        if not d.success or (d.kind == "unambiguous" and d.questions):
            print(f"{d.kind:11} {d.id} {d.text!r}: {d.status} after {d.questions} question(s) {d.answers}; "
                  f"got {d.got}, right {d.gold}")
    print(dialogue_table(summary))
    print(f"{summary['scenes']} bench scenes, {summary['seconds']:.0f} s, median {summary['median_turn_s'] * 1e3:.0f} ms "
          "per turn")


if __name__ == "__main__":
    main()
