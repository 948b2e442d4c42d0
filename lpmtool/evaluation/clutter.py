"""Perception on clutter piles, per pile and in total (issue 25): what `benchmarks/clutter.py` prints and
`lpmtool eval` summarises for a few benchmark piles.

Each pile is perceived in complete mode once (scored), then `repeats` more times (timed; the median of
`WorldModel.timings["total_s"]`, segmentation included). Per pile and in total: found / merged / split /
spurious / fragments (`matching`), colour / geometry / label accuracy, pose median and p90 (`pose`), ADD-S p90, BOP's average
recall over MSSD and MSPD (`bop`: every visible true object counts, a missed one as wrong), complete-perception
time, and segmentation alone without and with the separation of touching objects, alternating.
"""

from __future__ import annotations

import statistics

TARGETS = {"found": 0.98, "merged": 0.01, "split": 0.01, "color": 0.99, "geometry": 0.97, "label": 0.97,
           "ar": 0.90, "pile20_ms": 300}


def _family(table: dict, prefix: str) -> float | None:
    fam = table["families"].get(prefix)
    return None if fam is None else round(fam["accuracy"], 4)


def _bop_for(world_model, ground_truth, camera):
    """BOP recall rows of one pile: per visible true object, the pose of the matched candidate holding most of
    its pixels (a split object is judged by its largest part), or a miss."""
    import numpy as np

    from lpmtool.evaluation.bop import BopRecall
    from lpmtool.evaluation.matching import MIN_VISIBLE, match_objects

    matches = match_objects(world_model, ground_truth)
    mask = np.asarray(ground_truth.instance_mask).ravel()
    index = {t.id: i for i, t in enumerate(ground_truth.objects)}
    best: dict[str, tuple[int, object]] = {}
    for obj in world_model.objects:
        tid = matches.get(obj.id)
        if tid is None:
            continue
        own = int((mask[obj.pixels] == index[tid]).sum())
        if tid not in best or own > best[tid][0]:
            best[tid] = (own, obj)
    bop = BopRecall(image_width=camera.width)
    for t in ground_truth.objects:
        if t.visible_pixels < MIN_VISIBLE:
            continue
        obj = best.get(t.id, (0, None))[1]
        if obj is None:
            bop.add_missing()
        else:
            bop.add(obj.get("position"), obj.get("orientation"), t, camera)
    return bop


def _segmentation_side_by_side(obs, rounds: int) -> dict:
    """Median segmentation time (ms) without and with the separation of touching objects, alternating."""
    import time

    from lpmtool.perception import segment

    times: dict[str, list[float]] = {"without_separation": [], "with_separation": []}
    for r in range(rounds):
        for name in (("without_separation", "with_separation") if r % 2 == 0 else
                     ("with_separation", "without_separation")):
            start = time.perf_counter()
            segment(obs, {"separate": 0 if name == "without_separation" else 1})
            times[name].append(time.perf_counter() - start)
    return {k: round(1000 * statistics.median(v), 2) for k, v in times.items()}


def evaluate_piles(scene_ids: list[str], repeats: int = 1, *, progress=None) -> dict:
    from lpmtool import world
    from lpmtool.evaluation.bop import BopRecall
    from lpmtool.evaluation.perception import PerceptionScores
    from lpmtool.perception import Pipeline

    pipeline = Pipeline()
    _ = pipeline.label_model  # loaded before timing
    total = PerceptionScores()
    total_bop = BopRecall()
    rows = []
    warmed = False
    for sid in scene_ids:
        obs, gt = world.get_observation(sid), world.get_ground_truth(sid)
        if not warmed and repeats:  # the process's first perception pays imports and first-call costs
            pipeline.perceive(obs, "complete")
            warmed = True
        wm = pipeline.perceive(obs, "complete")
        times = [wm.timings["total_s"]]
        for _ in range(repeats):
            times.append(pipeline.perceive(obs, "complete").timings["total_s"])
        times = times[1:] if repeats else times
        seg_ms = _segmentation_side_by_side(obs, max(repeats, 1) * 2)
        pile = PerceptionScores()
        pile.add_scene(wm, gt)
        total.add_scene(wm, gt)
        bop = _bop_for(wm, gt, obs.camera)
        total_bop += bop
        table = pile.table()
        seg = table["segmentation"]
        pose = table["pose"]
        rows.append({
            "scene": sid, "objects": len(gt.objects), "visible": seg["visible"], "found": seg["found"],
            "merged": seg["merged"], "split": seg["split"], "spurious": seg["spurious"], "fragments": seg["fragments"],
            "candidates": seg["candidates"], "color": _family(table, "cd"), "geometry": _family(table, "gd"),
            "label": _family(table, "ld"),
            "translation_mm": pose["translation_mm"], "rotation_deg": pose["rotation_deg"],
            "add_s_mm": pose["add_s_mm"], "bop": bop.summary(),
            "complete_ms": round(1000 * statistics.median(times), 1), "segmentation_ms": seg_ms,
            "missed_ids": seg["missed_ids"], "merged_ids": seg["merged_ids"], "split_ids": seg["split_ids"]})
        if progress is not None:
            progress(f"{sid}: {rows[-1]['found']}/{rows[-1]['visible']} found, {rows[-1]['complete_ms']:.0f} ms")
    table = total.table()
    seg = table["segmentation"]
    pile20 = [r["complete_ms"] for r in rows if r["objects"] == 20]
    summary = {
        "piles": len(rows), "objects": sum(r["objects"] for r in rows), "visible": seg["visible"],
        "found": seg["found"], "merged": seg["merged"], "split": seg["split"], "spurious": seg["spurious"],
        "fragments": seg["fragments"], "candidates": seg["candidates"], "rates": seg["rates"],
        "color": _family(table, "cd"), "geometry": _family(table, "gd"), "label": _family(table, "ld"),
        "pose": {k: table["pose"][k] for k in ("translation_mm", "rotation_deg", "add_s_mm")},
        "bop": total_bop.summary(),
        "segmentation_ms": {k: round(statistics.median(r["segmentation_ms"][k] for r in rows), 2)
                            for k in ("without_separation", "with_separation")},
        "complete_ms": {"median": round(statistics.median(r["complete_ms"] for r in rows), 1),
                        "max": max(r["complete_ms"] for r in rows),
                        "pile20_median": round(statistics.median(pile20), 1) if pile20 else None,
                        "pile20_n": len(pile20)},
        "targets": TARGETS,
    }
    return {"summary": summary, "piles": rows}




def markdown(out: dict) -> str:
    """The totals of `evaluate_piles` as a Markdown table (``lpmtool eval``'s summary section)."""
    s = out["summary"]
    r, p, b = s["rates"], s["pose"], s["bop"]

    def f(v, spec=".3f"):
        return "-" if v is None else format(v, spec)

    rows = [("piles / objects", f"{s['piles']} / {s['objects']}"),
            ("found", f"{s['found']}/{s['visible']} ({r['found']:.1%})"),
            ("merged / split / spurious / fragments", f"{s['merged']} ({r['merged']:.1%}) / {s['split']} "
                                                      f"({r['split']:.1%}) / {s['spurious']} / {s['fragments']}"),
            ("colour / geometry / label", f"{f(s['color'])} / {f(s['geometry'])} / {f(s['label'])}"),
            ("translation median / p90 (mm)", f"{f(p['translation_mm']['median'], '.2f')} / "
                                              f"{f(p['translation_mm']['p90'], '.1f')}"),
            ("rotation median / p90 (deg)", f"{f(p['rotation_deg']['median'], '.2f')} / "
                                            f"{f(p['rotation_deg']['p90'], '.1f')}"),
            ("ADD-S p90 (mm)", f(p["add_s_mm"]["p90"], ".1f")),
            ("BOP AR (MSSD, MSPD)", f"{f(b['ar'])} ({f(b['ar_mssd'])}, {f(b['ar_mspd'])})"),
            ("complete perception per pile, median (ms)", f(s["complete_ms"]["median"], ".0f")),
            ("segmentation without / with separation (ms)",
             f"{s['segmentation_ms']['without_separation']:.1f} / {s['segmentation_ms']['with_separation']:.1f}")]
    return "\n".join(["| clutter piles | |", "|---|---|"] + [f"| {k} | {v} |" for k, v in rows])
