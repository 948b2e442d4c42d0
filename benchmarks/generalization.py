"""Generalization: accuracy per construction type on instructions whose construction the models never saw.

Trains an LPM and an SG model on the shipped corpus plus the generated training corpus with every held-out
construction type removed (`lpmtool.corpus.generated.HELD_OUT`), then runs the whole chain (LPM, adaptive and
complete perception, SG, reference semantics) on the generated benchmark corpus, whose scenes no model trained
on, and prints the accuracy per construction type, the absent- and ambiguous-referent rates and how many
clarification alternatives were re-checked (`lpmtool.experiments.generalization`). `lpmtool eval` runs the
same and writes it to results/generalization.md.

    .venv/bin/python benchmarks/generalization.py [--bench-scenes 30] [--train-scenes 90] [--pile-scenes 30]
        [--json] [--errors]

The same models are also tested on generated instructions over the clutter benchmark piles (`--pile-scenes`).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from lpmtool.experiments.generalization import BENCH_SCENES, PILE_SCENES, run_generalization  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bench-scenes", type=int, default=BENCH_SCENES)
    ap.add_argument("--train-scenes", type=int, default=None)
    ap.add_argument("--pile-scenes", type=int, default=PILE_SCENES, help="clutter benchmark piles also tested on "
                    "(0: none)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--errors", action="store_true", help="print every wrong answer")
    args = ap.parse_args()
    res = run_generalization(bench_scenes=args.bench_scenes, train_scenes=args.train_scenes,
                             pile_scenes=args.pile_scenes,
                             progress=lambda m: print(m, file=sys.stderr, flush=True))
    if args.json:
        print(json.dumps(res.to_dict(), indent=1))
        return
    print(res.markdown())
    print(f"\ntrained on {res.train_instructions} instructions in {res.train_s:.0f} s; tested in {res.test_s:.0f} s; "
          f"held-out types: adaptive {res.held_out_accuracy('adaptive'):.1%}, complete "
          f"{res.held_out_accuracy('complete'):.1%}; clarification alternatives re-checked: "
          f"{res.alternatives_ok}/{res.alternatives_checked} ground uniquely")
    if args.errors:
        for o in res.outcomes + (res.piles.outcomes if res.piles is not None else []):
            if not o.right:
                print(f"{o.mode:8} {o.type:28} {o.text!r}: {o.why}")


if __name__ == "__main__":
    main()
