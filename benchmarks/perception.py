"""Benchmark: complete vs adaptive perception per corpus scene, and segmentation alone.

One process, sequential; each configuration is run once per scene as a warm-up, then `--repeats` times, and the
median wall time (`WorldModel.timings["total_s"]`: point cloud + segmentation + elements) is reported. The label
model is loaded before timing. Timings on a shared machine are noisy: read the ratios, and rerun when the
machine is quiet.

    .venv/bin/python benchmarks/perception.py [--repeats 7] [--scenes scene01,scene02] [--json]

``--segmentation-against REV`` times segmentation alone against its version at git revision REV instead
(`lpmtool/perception/segmentation.py` with that revision's `cloud.py` and `snap_depth`, loaded from ``git show``
as separate modules into this process): CPU time (``time.process_time``), the two versions alternating round by
round, median over scenes × rounds; the candidates (ids, pixels) and the table plane are checked equal first.

    .venv/bin/python benchmarks/perception.py --segmentation-against 30e6e68 --repeats 31
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

#: realistic adaptive configurations (what the LPM infers for single- and two-referent instructions)
CONFIGURATIONS: dict[str, list[str]] = {
    "ball (pd:6dof|gd:sphere)": ["pd:6dof|gd:sphere"],
    "blue gear (gd:cylinder|cd:blue, pd:6dof|cd:blue)": ["gd:cylinder|cd:blue", "pd:6dof|cd:blue"],
    "crackers box (ld:crackers_box, pd:6dof|ld:crackers_box)": ["ld:crackers_box", "pd:6dof|ld:crackers_box"],
    "leftmost red block (rd:left, gd:cuboid|cd:red, pd:3dof|cd:red)": ["rd:left", "gd:cuboid|cd:red",
                                                                       "pd:3dof|cd:red"],
}


def _median_ms(values: list[float]) -> float:
    return 1000 * statistics.median(values)


def run(scene_ids: list[str] | None, repeats: int) -> dict:
    from lpmtool import world
    from lpmtool.perception import Pipeline, segment

    pipeline = Pipeline()
    _ = pipeline.label_model  # load (or train) before timing
    ids = scene_ids or world.list_scenes()
    rows = []
    for sid in ids:
        obs = world.get_observation(sid)
        configs = {"complete": "complete", **CONFIGURATIONS}
        segment(obs)
        for cfg in configs.values():
            pipeline.perceive(obs, cfg)
        seg_times = []
        for _ in range(repeats):
            t = time.perf_counter()
            segment(obs)
            seg_times.append(time.perf_counter() - t)
        row = {"scene": sid, "segmentation_ms": _median_ms(seg_times), "configs": {}}
        for name, cfg in configs.items():
            totals, kept, families = [], 0, {}
            for _ in range(repeats):
                wm = pipeline.perceive(obs, cfg)
                totals.append(wm.timings["total_s"])
                kept = len(wm.objects)
                for k, v in wm.timings.items():
                    families.setdefault(k, []).append(v)
            row["candidates"] = wm.candidates
            row["configs"][name] = {"median_ms": _median_ms(totals), "objects": kept,
                                    "timings_ms": {k: round(_median_ms(v), 2) for k, v in families.items()}}
        rows.append(row)
        print(f"{sid}: segmentation {row['segmentation_ms']:.1f} ms, complete "
              f"{row['configs']['complete']['median_ms']:.1f} ms", file=sys.stderr)
    summary = {"segmentation_ms": statistics.median(r["segmentation_ms"] for r in rows)}
    for name in ["complete", *CONFIGURATIONS]:
        ms = [r["configs"][name]["median_ms"] for r in rows]
        ratio = [r["configs"][name]["median_ms"] / r["segmentation_ms"] for r in rows]
        summary[name] = {"median_ms": statistics.median(ms), "max_ms": max(ms),
                         "median_ratio_to_segmentation": statistics.median(ratio), "max_ratio": max(ratio)}
    return {"repeats": repeats, "scenes": rows, "summary": summary}


def _segmentation_at(rev: str):
    """`lpmtool.perception.segmentation` as it was at git revision `rev`, with that revision's `cloud.py` and
    `observation.py` (for `snap_depth`), as modules of their own."""
    import subprocess
    import types
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent

    def source(path: str) -> str:
        return subprocess.run(["git", "-C", str(root), "show", f"{rev}:{path}"], capture_output=True, text=True,
                              check=True).stdout

    def load(name: str, text: str) -> types.ModuleType:
        module = types.ModuleType(name)
        sys.modules[name] = module
        exec(compile(text, f"{rev}:{name}", "exec"), module.__dict__)
        return module

    tag = "_rev_" + "".join(c if c.isalnum() else "_" for c in rev)
    load(f"{tag}_observation", source("lpmtool/observation.py"))
    load(f"{tag}_cloud", source("lpmtool/perception/cloud.py").replace(
        "from lpmtool.observation import", f"from {tag}_observation import"))
    text = source("lpmtool/perception/segmentation.py")
    text = text.replace("from lpmtool.observation import", f"from {tag}_observation import")
    text = text.replace("from lpmtool.perception.cloud import", f"from {tag}_cloud import")
    return load(f"{tag}_segmentation", text)


def segmentation_against(rev: str, scene_ids: list[str] | None, repeats: int) -> dict:
    import numpy as np

    from lpmtool import world
    from lpmtool.perception import segmentation as current

    versions = {rev: _segmentation_at(rev), "working tree": current}
    observations = [world.get_observation(sid) for sid in (scene_ids or world.list_scenes())]
    for obs in observations:  # warm-up, and the same output
        a, b = (m.segment(obs) for m in versions.values())
        same = ([c.id for c in a.candidates] == [c.id for c in b.candidates]
                and all(np.array_equal(x.pixels, y.pixels) for x, y in zip(a.candidates, b.candidates, strict=True))
                and np.array_equal(a.table.normal, b.table.normal) and a.table.offset == b.table.offset)
        if not same:
            raise SystemExit(f"{obs.scene_id}: the two versions segment differently")
    times: dict[str, list[float]] = {name: [] for name in versions}
    order = list(versions)
    for r in range(repeats):
        for name in order if r % 2 == 0 else order[::-1]:
            for obs in observations:
                t = time.process_time()
                versions[name].segment(obs)
                times[name].append(time.process_time() - t)
    before, after = (_median_ms(times[name]) for name in order)
    return {"rev": rev, "repeats": repeats, "scenes": len(observations), "before_ms": before, "after_ms": after,
            "ratio": after / before}


def print_table(result: dict) -> None:
    names = ["complete", *CONFIGURATIONS]
    short = ["complete", *[n.split(" (")[0] for n in CONFIGURATIONS]]
    print("| scene | K | seg ms | " + " | ".join(f"{s} ms (×seg)" for s in short) + " |")
    print("|---|---|---|" + "---|" * len(names))
    for r in result["scenes"]:
        seg = r["segmentation_ms"]
        cells = [f"{r['configs'][n]['median_ms']:.1f} ({r['configs'][n]['median_ms'] / seg:.2f})" for n in names]
        print(f"| {r['scene']} | {r['candidates']} | {seg:.1f} | " + " | ".join(cells) + " |")
    s = result["summary"]
    print(f"\nmedian over scenes: segmentation {s['segmentation_ms']:.1f} ms; " + "; ".join(
        f"{n}: {s[n]['median_ms']:.1f} ms (×{s[n]['median_ratio_to_segmentation']:.2f}, max ×{s[n]['max_ratio']:.2f})"
        for n in names))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--scenes", default=None, help="comma-separated scene ids (default: all corpus scenes)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--segmentation-against", metavar="REV", default=None,
                    help="time segmentation alone, side by side with its version at git revision REV")
    args = ap.parse_args(argv)
    ids = [s for s in args.scenes.split(",") if s] if args.scenes else None
    if args.segmentation_against:
        result = segmentation_against(args.segmentation_against, ids, args.repeats)
        if args.json:
            json.dump(result, sys.stdout, indent=2)
            print()
        else:
            print(f"segmentation CPU, median over {result['scenes']} scenes x {result['repeats']} rounds: "
                  f"{result['rev']} {result['before_ms']:.2f} ms, working tree {result['after_ms']:.2f} ms "
                  f"(x{result['ratio']:.3f})")
        return 0
    result = run(ids, args.repeats)
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        print()
    else:
        print_table(result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
