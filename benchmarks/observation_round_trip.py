"""Round trip of every corpus scene through an observation folder: perception on the saved frame vs in memory.

    .venv/bin/python benchmarks/observation_round_trip.py [--scenes scene01,scene02] [--no-transform]

Each scene's cached render is written with `lpmtool.observation_io.save_observation` (depth in 0.2 mm units),
read back with `load_observation`, and perceived in complete mode both ways. Printed per scene: the largest
depth difference, whether the candidates, colours, geometries, labels and regions are the same, the largest
position and box-corner differences, and the smallest pixel overlap (IoU) of a candidate with its twin.
With ``--no-transform`` the camera-to-robot transform is left out and the robot frame is estimated from the
depth (positions then differ by the estimate's offset, a few millimetres).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np


def compare(a, b) -> dict:
    """Differences between two world models of the same frame (objects paired by id)."""
    same_ids = [o.id for o in a.objects] == [o.id for o in b.objects]
    out = {"objects": len(a.objects), "same_ids": same_ids, "discrete_differences": [], "position_mm": 0.0,
           "box_mm": 0.0, "min_iou": 1.0}
    if not same_ids:
        return out
    for x, y in zip(a.objects, b.objects, strict=True):
        for key in ("color", "geometry", "label", "region"):
            if x.get(key) != y.get(key):
                out["discrete_differences"].append(f"{x.id} {key}: {x.get(key)} / {y.get(key)}")
        if x.has("position"):
            out["position_mm"] = max(out["position_mm"], 1e3 * float(np.abs(np.subtract(x.get("position"),
                                                                                       y.get("position"))).max()))
        if x.has("aabb"):
            d = max(float(np.abs(np.subtract(p, q)).max()) for p, q in zip(x.get("aabb"), y.get("aabb"), strict=True))
            out["box_mm"] = max(out["box_mm"], 1e3 * d)
        iou = len(np.intersect1d(x.pixels, y.pixels)) / len(np.union1d(x.pixels, y.pixels))
        out["min_iou"] = min(out["min_iou"], iou)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default=None, help="comma-separated scene ids (default: all corpus scenes)")
    parser.add_argument("--no-transform", action="store_true", help="estimate the robot frame from the depth")
    args = parser.parse_args()
    from lpmtool import world
    from lpmtool.observation_io import load_observation, save_observation
    from lpmtool.perception import Pipeline

    ids = args.scenes.split(",") if args.scenes else world.list_scenes()
    pipeline = Pipeline()
    exact = 0
    with tempfile.TemporaryDirectory() as tmp:
        for sid in ids:
            memory = world.get_observation(sid)
            folder = save_observation(memory, Path(tmp) / sid, scene=sid, with_transform=not args.no_transform)
            loaded, _, _ = load_observation(str(folder))
            depth_mm = 1e3 * float(np.nanmax(np.abs(loaded.depth.astype(np.float64) - memory.depth)))
            r = compare(pipeline.perceive(memory, "complete"), pipeline.perceive(loaded, "complete"))
            same = r["same_ids"] and not r["discrete_differences"]
            exact += same
            print(f"{sid}: depth ≤ {depth_mm:.3f} mm, {r['objects']} objects, "
                  f"{'same' if same else 'DIFFERENT'} candidates and properties, position ≤ {r['position_mm']:.2f} mm, "
                  f"box ≤ {r['box_mm']:.2f} mm, pixel IoU ≥ {r['min_iou']:.4f}"
                  + "".join(f"\n    {d}" for d in r["discrete_differences"]))
    print(f"{exact}/{len(ids)} scenes: the same world model from the folder as from memory")
    return 0 if exact == len(ids) else 1


if __name__ == "__main__":
    sys.exit(main())
