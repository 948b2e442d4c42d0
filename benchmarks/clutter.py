"""Benchmark: perception on the clutter benchmark piles (issue 25), per pile and in total.

Each pile (default: the 30 benchmark piles ``pile90000..pile90029`` of `lpmtool.world.clutter_sets.BENCH_SEEDS`,
never trained on) is perceived in complete mode once (scored), then `--repeats` more times (timed; the median of
`WorldModel.timings["total_s"]`, segmentation included, is the pile's complete-perception time). One process,
sequential, label model loaded first. Reported per pile and in total:

- segmentation: found / merged / split / spurious (`lpmtool.evaluation.matching`);
- colour, geometry, label accuracy over the matched candidates;
- pose: translation (mm) and rotation (deg, symmetry-aware) median and p90, ADD-S p90 (`evaluation.pose`);
- BOP average recall over MSSD and MSPD at BOP's thresholds (`evaluation.bop`; every visible true object counts,
  a missed one as wrong);
- complete perception time per pile (ms) and, for the 20-object piles, its median against the 300 ms target;
- segmentation alone without and with the separation of touching objects (`perception.separation`), the two
  alternating, the median of each.

    .venv/bin/python benchmarks/clutter.py [--scenes pile90000,...] [--limit N] [--repeats 2] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys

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


def run(scene_ids: list[str], repeats: int) -> dict:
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
        if not warmed:  # the process's first perception pays imports and first-call costs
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
            "merged": seg["merged"], "split": seg["split"], "spurious": seg["spurious"],
            "candidates": seg["candidates"], "color": _family(table, "cd"), "geometry": _family(table, "gd"),
            "label": _family(table, "ld"),
            "translation_mm": pose["translation_mm"], "rotation_deg": pose["rotation_deg"],
            "add_s_mm": pose["add_s_mm"], "bop": bop.summary(),
            "complete_ms": round(1000 * statistics.median(times), 1), "segmentation_ms": seg_ms,
            "missed_ids": seg["missed_ids"], "merged_ids": seg["merged_ids"], "split_ids": seg["split_ids"]})
        print(f"{sid}: {rows[-1]['found']}/{rows[-1]['visible']} found, {rows[-1]['complete_ms']:.0f} ms",
              file=sys.stderr)
    table = total.table()
    seg = table["segmentation"]
    pile20 = [r["complete_ms"] for r in rows if r["objects"] == 20]
    summary = {
        "piles": len(rows), "objects": sum(r["objects"] for r in rows), "visible": seg["visible"],
        "found": seg["found"], "merged": seg["merged"], "split": seg["split"], "spurious": seg["spurious"],
        "candidates": seg["candidates"], "rates": seg["rates"],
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


def _fmt(v, spec=".3f") -> str:
    return "-" if v is None else format(v, spec)


def print_report(out: dict) -> None:
    print(f"{'pile':10} {'obj':>3} {'found':>7} {'mrg':>3} {'spl':>3} {'spur':>4} {'col':>5} {'geo':>5} "
          f"{'lab':>5} {'t p90':>6} {'r p90':>6} {'AR':>5} {'ms':>6}")
    for r in out["piles"]:
        print(f"{r['scene']:10} {r['objects']:3d} {r['found']:3d}/{r['visible']:<3d} {r['merged']:3d} "
              f"{r['split']:3d} {r['spurious']:4d} {_fmt(r['color'])} {_fmt(r['geometry'])} {_fmt(r['label'])} "
              f"{_fmt(r['translation_mm']['p90'], '6.1f')} {_fmt(r['rotation_deg']['p90'], '6.1f')} "
              f"{_fmt(r['bop']['ar'], '.3f')} {r['complete_ms']:6.0f}")
    s = out["summary"]
    rates = s["rates"]
    p = s["pose"]
    print(f"total: {s['piles']} piles, {s['objects']} objects; found {s['found']}/{s['visible']} "
          f"({rates['found']:.1%}), merged {s['merged']} ({rates['merged']:.1%}), split {s['split']} "
          f"({rates['split']:.1%}), spurious {s['spurious']}/{s['candidates']} candidates")
    print(f"colour {_fmt(s['color'])}  geometry {_fmt(s['geometry'])}  label {_fmt(s['label'])}")
    print(f"pose: translation median {_fmt(p['translation_mm']['median'], '.2f')} mm p90 "
          f"{_fmt(p['translation_mm']['p90'], '.1f')} mm; rotation median {_fmt(p['rotation_deg']['median'], '.2f')}"
          f" deg p90 {_fmt(p['rotation_deg']['p90'], '.1f')} deg; ADD-S p90 {_fmt(p['add_s_mm']['p90'], '.1f')} mm"
          f" (n={p['translation_mm']['n']})")
    b = s["bop"]
    print(f"BOP AR {_fmt(b['ar'])} (MSSD {_fmt(b['ar_mssd'])}, MSPD {_fmt(b['ar_mspd'])}; {b['estimated']}/{b['n']}"
          " objects estimated)")
    g = s["segmentation_ms"]
    print(f"segmentation per pile (median, side by side): {g['without_separation']:.1f} ms without the separation"
          f" of touching objects, {g['with_separation']:.1f} ms with it")
    c = s["complete_ms"]
    print(f"complete perception per pile: median {c['median']:.0f} ms, max {c['max']:.0f} ms; 20-object piles "
          f"median {_fmt(c['pile20_median'], '.0f')} ms (n={c['pile20_n']}, target <= {TARGETS['pile20_ms']} ms)")


def main(argv: list[str] | None = None) -> int:
    from lpmtool.errors import BadInput
    from lpmtool.world import load_spec
    from lpmtool.world.clutter_sets import bench_ids

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", help="comma-separated pile ids (default: the 30 benchmark piles)")
    ap.add_argument("--limit", type=int, help="only the first N piles")
    ap.add_argument("--repeats", type=int, default=2, help="timed complete runs per pile after the scored one")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    ids = [s.strip() for s in args.scenes.split(",") if s.strip()] if args.scenes else bench_ids()
    if args.limit is not None:
        ids = ids[: args.limit]
    try:
        if args.repeats < 0 or not ids:
            raise BadInput("--repeats must be >= 0 and at least one pile given")
        for sid in ids:
            load_spec(sid)
    except BadInput as exc:
        print(f"clutter: error: {exc}", file=sys.stderr)
        return 2
    out = run(ids, args.repeats)
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print_report(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
