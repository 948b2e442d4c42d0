"""The paper's Tables 1–4 on clutter piles (issue 25.5): the instructions generated over the first benchmark
piles (`lpmtool.corpus.generated`, purpose ``piles``: never trained on), grounded by the production models as
``lpmtool ground`` does, in both modes, side by side.

- *Table 1 (LPM)*: the share of instructions whose inferred root configuration is the gold one (as a set).
- *Table 2 (perception)*: per instruction, adaptive perception (T2, Υ*) against complete perception (T4, Υ) of
  the same pile, one after the other: the median of each and the median of the per-instruction ratios, from the
  pipeline's own timings (wall, as the paper-protocol tables), and beside them the CPU time of the whole chain
  (`time.process_time` around each ``ground``), which a shared machine does not inflate.
- *Table 3 (SG)*: grounding accuracy in each mode (the generalization benchmark's scoring: the constraints in
  true ids equal the gold ones; ``ambiguous`` with alternatives that parse and ground alone; ``nothing``), and
  the SG time (T3 on Υ*, T5 on Υ).
- *Table 4 (task success)*: the grounded instructions carried out by the simulated arm (`lpmtool.execute`), judged
  by the simulator afterwards (`exp4_task_success.classify`), in each mode.

The piles' models are the production ones, so unlike the paper-protocol tables nothing is trained or held
out per fold here: the piles and their instructions are what is unseen.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

MODES = ("adaptive", "complete")


def _median(xs: list[float]) -> float | None:
    return round(statistics.median(xs), 6) if xs else None


def _ground_both(grounder: Any, ins: Any, true_ids: Any) -> dict[str, dict[str, Any]]:
    """The instruction grounded adaptive, then complete: result, whether right, timings."""
    from lpmtool.experiments.generalization import GeneralizationResults, _score

    out = {}
    for mode in MODES:
        cpu = time.process_time()
        r = grounder.ground(ins.spec, ins.phrases, complete=mode == "complete", true_ids=true_ids)
        cpu = time.process_time() - cpu
        right, why = _score(ins, r, grounder, GeneralizationResults())
        t = r.timings
        out[mode] = {"result": r, "right": bool(right), "why": why, "chain_cpu_s": cpu,
                     "perception_s": float(t.get("t2_s" if mode == "adaptive" else "t4_s", 0.0)),
                     "sg_s": float(t.get("t3_s" if mode == "adaptive" else "t5_s", 0.0)),
                     "objects": len(r.world_model.objects)}
    return out


def run_pile_tables(n_piles: int, *, execution: bool = True, grounder: Any = None, limit: int | None = None,
                    progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Tables 1–4 over the generated instructions of the first `n_piles` benchmark piles (module docstring);
    `limit`: only the first that many instructions."""
    from lpmtool.corpus.generated import generated_corpus
    from lpmtool.evaluation.matching import TrueIds
    from lpmtool.grounder import Grounder

    say = progress or (lambda m: None)
    instructions = generated_corpus("piles", n_scenes=n_piles).instructions[:limit]
    if grounder is None:  # the production models, on a pipeline that never reuses an observation's work (timed)
        shipped = Grounder()
        grounder = Grounder.of(shipped.lpm, shipped.sg)
    true_ids = TrueIds()
    if instructions:  # imports, the first render, model loading: not in the first measurement
        _ground_both(grounder, instructions[0], true_ids)
    rows = []
    for k, ins in enumerate(instructions):
        both = _ground_both(grounder, ins, true_ids)
        inferred = both["adaptive"]["result"].perceptual_symbols
        rows.append({"id": ins.id, "scene": ins.scene, "text": ins.text, "status": ins.status,
                     "lpm_right": sorted(inferred) == sorted(ins.root_perceptual),
                     **{m: {key: v for key, v in both[m].items() if key != "result"} for m in MODES}})
        if (k + 1) % 20 == 0:
            say(f"pile tables: {k + 1}/{len(instructions)} instructions grounded")
    result: dict[str, Any] = {"piles": sorted({r["scene"] for r in rows}), "instructions": len(rows),
                              "rows": rows, "summary": summarise(rows)}
    if execution:
        result["table4"] = _task_success(grounder, [i for i in instructions if i.status == "grounded"], true_ids)
    return result


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Tables 1–3 from the per-instruction rows of `run_pile_tables`."""
    n = len(rows)
    out: dict[str, Any] = {"instructions": n, "grounded_instructions": sum(r["status"] == "grounded" for r in rows),
                           "lpm_accuracy": sum(r["lpm_right"] for r in rows) / n if n else None}
    for m in MODES:
        out[m] = {"sg_accuracy": sum(r[m]["right"] for r in rows) / n if n else None,
                  "perception_s": _median([r[m]["perception_s"] for r in rows]),
                  "sg_s": _median([r[m]["sg_s"] for r in rows]),
                  "chain_cpu_s": _median([r[m]["chain_cpu_s"] for r in rows]),
                  "objects": _median([float(r[m]["objects"]) for r in rows])}
    ratios = [r["adaptive"]["perception_s"] / r["complete"]["perception_s"] for r in rows
              if r["complete"]["perception_s"] > 0]
    cpu = [r["adaptive"]["chain_cpu_s"] / r["complete"]["chain_cpu_s"] for r in rows if r["complete"]["chain_cpu_s"] > 0]
    out["perception_ratio"] = _median(ratios)  # T2 / T4, per instruction
    out["chain_cpu_ratio"] = _median(cpu)
    return out


def _task_success(grounder: Any, instructions: list[Any], true_ids: Any) -> dict[str, Any]:
    """Table 4 on the piles: `exp4_task_success.run_task_success` with the production grounder."""
    from lpmtool.execute.run import execute
    from lpmtool.experiments.exp4_task_success import run_task_success, table4

    def runner(scene: str, text: str, complete: bool) -> dict[str, Any]:
        return execute(grounder, scene, text, complete=complete, true_ids=true_ids)

    records = run_task_success(instructions, runner)
    rows = table4(records).to_dict("records") if records else []
    return {"rows": rows, "failures": [{"mode": r.mode, "instruction": r.instruction, "kind": r.kind,
                                        "reason": r.reason} for r in records if not r.success]}


def _share(x: float | None) -> str:
    return "—" if x is None else f"{x:.2f}"


def _pct(x: float | None) -> str:
    return "—" if x is None else f"{100 * x:.1f}%"


def _ms(x: float | None) -> str:
    return "—" if x is None else f"{1000 * x:.1f}"


def markdown(result: dict[str, Any]) -> str:
    """Tables 1–4 on the piles, in Markdown."""
    s = result["summary"]
    piles = result["piles"]
    where = f"{piles[0]}..{piles[-1]}" if piles else "no pile"
    lines = [f"Tables 1–4 on the clutter piles {where}: {s['instructions']} generated instructions "
             f"({s['grounded_instructions']} grounded, the rest `ambiguous` or `nothing` by design), production "
             "models, both modes side by side (`lpmtool.experiments.pile_tables`).", "",
             f"- Table 1 (LPM): root configuration exactly right on {_pct(s['lpm_accuracy'])} of the instructions.",
             "", "| | adaptive (Υ*) | complete (Υ) |", "|---|---|---|",
             f"| Table 2: perception, median ms (T2 / T4, wall) | {_ms(s['adaptive']['perception_s'])} | "
             f"{_ms(s['complete']['perception_s'])} |",
             f"| Table 2: objects in the world model, median | {s['adaptive']['objects']} | "
             f"{s['complete']['objects']} |",
             f"| Table 3: grounding accuracy | {_pct(s['adaptive']['sg_accuracy'])} | "
             f"{_pct(s['complete']['sg_accuracy'])} |",
             f"| Table 3: SG, median ms (T3 / T5) | {_ms(s['adaptive']['sg_s'])} | {_ms(s['complete']['sg_s'])} |",
             f"| whole chain, median CPU ms | {_ms(s['adaptive']['chain_cpu_s'])} | "
             f"{_ms(s['complete']['chain_cpu_s'])} |"]
    t4 = result.get("table4")
    if t4 is not None:
        by_mode = {r["mode"]: r for r in t4["rows"]}
        cells = []
        for m in MODES:
            r = by_mode.get(m)
            cells.append("—" if r is None else f"{100 * r['success_rate']:.0f}% of {r['instructions']}")
        lines.append(f"| Table 4: task success (grounded instructions) | {cells[0]} | {cells[1]} |")
    lines += ["", f"Per instruction, median: adaptive perception takes {_share(s['perception_ratio'])} of complete "
              f"perception's wall time (T2/T4), the whole chain {_share(s['chain_cpu_ratio'])} of its CPU time."]
    if t4 is not None and t4["failures"]:  # every failure with its reason is in pile_tables.json
        from collections import Counter

        counts = Counter((f["mode"], f["kind"]) for f in t4["failures"])
        lines += ["", "Table 4 failures by kind: " + "; ".join(
            f"{m}: " + ", ".join(f"{k} {n}" for (mm, k), n in sorted(counts.items()) if mm == m)
            for m in MODES if any(mm == m for mm, _ in counts))]
    return "\n".join(lines)
