"""Sizes of the SG's symbol space Γ^S on the complete Υ and the adaptive Υ* of every corpus instruction.

Per-phrase SG time is linear in the symbol space (each candidate is scored once per child combination), so the
ratio of the mean sizes bounds the per-phrase speed-up T5/T3 that any engine could reach on this corpus.
Υ* is perceived under the instruction's gold root Γ^P configuration.

    .venv/bin/python benchmarks/sg_space.py [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from lpmtool.corpus import load_corpus  # noqa: E402
from lpmtool.models.sg import grounding_space  # noqa: E402
from lpmtool.perception import Pipeline  # noqa: E402
from lpmtool.world import get_observation  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    pipeline = Pipeline()
    complete: dict[str, object] = {}
    rows = []
    for inst in load_corpus().instructions:
        obs = get_observation(inst.scene)
        if inst.scene not in complete:
            complete[inst.scene] = pipeline.perceive(obs, "complete")
        adaptive = pipeline.perceive(obs, inst.root_perceptual)
        full = complete[inst.scene]
        rows.append((len(adaptive.objects), len(full.objects), len(grounding_space(adaptive)),
                     len(grounding_space(full))))
    a = np.array(rows, dtype=float)
    out = {"instructions": len(rows), "objects_adaptive": a[:, 0].mean(), "objects_complete": a[:, 1].mean(),
           "space_adaptive": a[:, 2].mean(), "space_complete": a[:, 3].mean(),
           "space_ratio_of_means": a[:, 3].mean() / a[:, 2].mean()}
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{out['instructions']} instructions: objects Υ* {out['objects_adaptive']:.2f} / Υ "
              f"{out['objects_complete']:.2f}; |Γ^S| Υ* {out['space_adaptive']:.1f} / Υ {out['space_complete']:.1f}; "
              f"ratio of means {out['space_ratio_of_means']:.2f}")


if __name__ == "__main__":
    main()
