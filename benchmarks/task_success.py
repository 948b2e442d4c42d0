"""Task success of `lpmtool execute` on the corpus instructions, adaptive vs complete perception (Table 4).

    .venv/bin/python benchmarks/task_success.py [--modes adaptive,complete] [--limit N] [--scenes s1,s2]
                                                [--json results/task_success.json]

The same measurement as Table 4 of ``lpmtool eval`` (`lpmtool.experiments.exp4_task_success`, whose `classify`
this uses), with a line per instruction and subsets. Each instruction is grounded by `Grounder` (as `lpmtool
ground`), carried out by the simulated Panda (`lpmtool.execute`), and judged by the ground truth. It succeeds when its constraints, mapped to true ids by the
perception matching, equal the gold root constraints AND every check passes. Failures are named by kind:

- ``perception``: a gold referent or landmark has no candidate in the world model (not segmented, or left out of
  Υ*), or a constraint's object matches no true object;
- ``grounding``: status ambiguous/nothing, no constraint, or constraints other than the gold ones;
- ``grasp``: the pick failed (no seal, nothing lifted, the wrong object lifted, another object lifted or moved);
- ``place``: the referent did not end near/on/in the landmark, or something else moved.

Time per instruction is grounding + planning + simulation, in one process after a warm-up, sequentially.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from lpmtool.corpus import load_corpus  # noqa: E402
from lpmtool.execute.run import execute  # noqa: E402
from lpmtool.experiments.exp4_task_success import classify  # noqa: E402
from lpmtool.grounder import Grounder  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--modes", default="adaptive,complete")
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--scenes", default=None)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    corpus = load_corpus()
    instructions = list(corpus.instructions)
    if args.scenes:
        keep = set(args.scenes.split(","))
        instructions = [i for i in instructions if i.scene in keep]
    if args.limit:
        instructions = instructions[: args.limit]
    grounder = Grounder()
    execute(grounder, instructions[0].scene, instructions[0].text)  # warm-up (imports, first render, trees)
    results: dict[str, list[dict]] = {}
    for mode in args.modes.split(","):
        rows = []
        for ins in instructions:
            t0 = time.perf_counter()
            out = execute(grounder, ins.scene, ins.text, complete=(mode == "complete"))
            wall = time.perf_counter() - t0
            ok, kind, why = classify(out, ins.constraints)
            t = out["timings"]
            rows.append({"id": ins.id, "success": ok, "kind": kind, "reason": why, "seconds": wall,
                         "grounding_s": t["grounding_s"], "planning_s": t["planning_s"],
                         "simulation_s": t["simulation_s"]})
            print(f"{mode:8s} {ins.id}  {'ok  ' if ok else 'FAIL'} {wall:5.2f} s  {kind or ''} {why}", flush=True)
        results[mode] = rows
    print()
    summary = {}
    for mode, rows in results.items():
        secs = np.array([r["seconds"] for r in rows])
        ci = 1.96 * secs.std(ddof=1) / np.sqrt(len(secs)) if len(secs) > 1 else 0.0
        kinds = Counter(r["kind"] for r in rows if r["kind"])
        rate = float(np.mean([r["success"] for r in rows]))
        summary[mode] = {"instructions": len(rows), "success_rate": rate, "seconds_mean": float(secs.mean()),
                         "seconds_ci95": float(ci), "failures": dict(kinds),
                         "simulation_s_mean": float(np.mean([r["simulation_s"] for r in rows])),
                         "grounding_s_mean": float(np.mean([r["grounding_s"] for r in rows]))}
        print(f"{mode:8s} success {rate:.1%} of {len(rows)}; {secs.mean():.2f} ± {ci:.2f} s per instruction "
              f"(grounding {summary[mode]['grounding_s_mean']:.2f} s, simulation "
              f"{summary[mode]['simulation_s_mean']:.2f} s); failures {dict(kinds)}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"summary": summary, "rows": results}, indent=1))


if __name__ == "__main__":
    main()
