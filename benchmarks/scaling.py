"""The scaling study (`lpmtool.experiments.scaling`) on its own, with the shipped models: worlds of 5 to 400 objects.

Per size, one generated world (the corpus generator's, with gold-annotated instructions grounded in it; cached in
``.cache/experiments/scaling/``) and `--instructions` of its instructions: T1 (LPM), T2 (adaptive perception, the
registration after grounding included), T4 (complete perception), T3 and T5 (SG per phrase), medians of
`--repeats`, sequential, in this process. The LPM and the SG are the shipped models (`models/`), not refitted on
the corpus as `lpmtool eval --scaling` does. Past 100 objects the camera's frame grows with the table
(`lpmtool.world.render.camera_pose`: 906×680 at 200, 1280×960 at 400), and each world's visible pixels per
object (ground truth, median and 10th percentile) and occluded count are printed beside the table.

    .venv/bin/python benchmarks/scaling.py                           # 5, 20, 100, 200, 400 objects, 5 each
    .venv/bin/python benchmarks/scaling.py --sizes 5,100 --instructions 5 --repeats 3 --json out.json
    .venv/bin/python benchmarks/scaling.py --sizes 5,10,20,40,70,100 -r 2 --png docs/figures/scaling.png
"""

from __future__ import annotations

import argparse
import json
import os
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="5,20,100,200,400", help="comma-separated object counts (5-400)")
    parser.add_argument("--instructions", type=int, default=5, help="instructions per world")
    parser.add_argument("-r", "--repeats", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=None, help="write the records and the table here")
    parser.add_argument("--png", default=None, help="draw the run-times against the world size here (scaling.png)")
    args = parser.parse_args()

    import numpy as np

    from lpmtool import paths
    from lpmtool.corpus import load_corpus
    from lpmtool.experiments import scaling
    from lpmtool.experiments.progress import Reporter
    from lpmtool.experiments.toolkit import load_toolkit
    from lpmtool.models import LanguagePerceptionModel, SymbolGroundingModel

    sizes = [int(s) for s in args.sizes.split(",")]
    toolkit = load_toolkit()
    models = paths.models_dir()
    lpm = LanguagePerceptionModel.load(models / "lpm.npz")
    sg = SymbolGroundingModel.load(models / "sg.npz")
    load, cpu, wall = os.getloadavg()[0], time.process_time(), time.perf_counter()
    records = []
    for n in sizes:  # one size at a time, each row printed as it is done (a 400-object world takes minutes)
        got = scaling.run_scaling(toolkit, load_corpus().instructions, lpm, sg, sizes=[n],
                                  per_world=args.instructions, repeats=args.repeats, seed=args.seed,
                                  reporter=Reporter())
        records += got
        row = scaling.scaling_table(got).iloc[0]
        print(f"{n} objects: T4 {row['T4_s']:.3f} s, T1+T2 {row['T1T2_s']:.3f} s (ratio {row['T4_s'] / row['T1T2_s']:.2f}), "
              f"T5 {row['T5_ms']:.2f} / T3 {row['T3_ms']:.2f} ms per phrase (ratio {row['T5_ms'] / row['T3_ms']:.2f}); "
              f"{time.process_time() - cpu:.0f} s CPU so far, load {os.getloadavg()[0]:.1f}", flush=True)
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    df = scaling.scaling_table(records)
    df["perception_ratio"] = df["T4_s"] / df["T1T2_s"]
    df["sg_ratio"] = df["T5_ms"] / df["T3_ms"]
    visible = []
    for n in sizes:  # the worlds are cached now: their ground truth says what the camera saw
        spec, _ = toolkit.world_with_instructions(n, args.instructions, args.seed + n)
        truth = toolkit.ground_truth(spec)
        px = np.array([o.visible_pixels for o in truth.objects])
        obs = toolkit.observation(spec)
        visible.append({"objects": n, "frame": f"{obs.rgb.shape[1]}x{obs.rgb.shape[0]}",
                        "visible_px_median": float(np.median(px)), "visible_px_p10": float(np.percentile(px, 10)),
                        "occluded": int(sum(o.occluded for o in truth.objects))})
    cols = ["objects", "instructions", "T4_s", "T1T2_s", "T2_s", "perception_ratio", "T5_ms", "T3_ms", "sg_ratio",
            "complete_objects", "adaptive_objects", "sg_accuracy_adaptive", "sg_accuracy_complete"]
    print(df[cols].to_markdown(index=False, floatfmt=".3f"))
    print()
    print("\n".join(f"{v['objects']} objects: frame {v['frame']}, visible pixels per object median "
                    f"{v['visible_px_median']:.0f} (10th percentile {v['visible_px_p10']:.0f}), occluded "
                    f"{v['occluded']}" for v in visible))
    print(f"adaptive growth {sizes[0]} -> {sizes[-1]} objects (T1+T2): {scaling.growth(df, 'T1T2_s'):.2f}x; "
          f"{cpu:.0f} s CPU, {wall:.0f} s wall, load average {load:.1f} -> {os.getloadavg()[0]:.1f}")
    if args.png:
        from lpmtool.experiments import figures

        with open(args.png, "wb") as f:
            f.write(figures.png_bytes(figures.scaling_figure(df)))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"records": [r.to_dict() for r in records], "table": df.to_dict(orient="records"),
                       "visible": visible}, f, indent=1)


if __name__ == "__main__":
    main()
