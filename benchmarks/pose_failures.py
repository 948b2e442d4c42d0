"""Why the wrong 6-DOF poses on the clutter piles are wrong: one line per wrong pose, and a breakdown by cause.

Complete perception of each pile; each posed object is matched to its true object (evaluation only) and scored
(`lpmtool.evaluation.pose`). A pose is *wrong* when its translation error is above `--mm` or its rotation error
(symmetry-aware) above `--deg`. Each wrong pose is put in the first cause that holds:

- ``mixed``: the candidate's pixels are less than `PURE` one object (a candidate holding parts of two: the
  segmentation's, not the registration's);
- ``partial``: the candidate shows less than `WHOLE` of the object's visible pixels (split or cut);
- ``wrong_model``: the registered catalogue kind is not the true kind (a wrong label or geometry chose it);
- ``poor_fit``: the right kind, but its residual is above `registration.RESTART_RESIDUAL` (the search did not
  find the pose: global registration's case);
- ``good_fit``: the right kind with a good residual, still wrong (an ambiguous view: a symmetric-looking face).

    PYTHONPATH=. .venv/bin/python benchmarks/pose_failures.py [--scenes pile90000,...] [--json]
        [--without flips,global,free_space,override]

``--without`` leaves registration steps out (each replaced by "keep the fit"; ``override``: recognition's
`override_shape`), to measure what each brings on the same tree and the same segmentation.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

PURE, WHOLE = 0.85, 0.7
CAUSES = ("mixed", "partial", "wrong_model", "poor_fit", "good_fit")


def _recorded_residuals():  # noqa: ANN202 - installs a recorder, returns its dict
    """Wrap the pose element's registration so each returned pose's residual can be looked up by position."""
    from lpmtool.perception import pose

    seen: dict[bytes, float] = {}

    def recording(register):  # noqa: ANN001, ANN202
        def wrapped(problems, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN202
            regs = register(problems, *args, **kwargs)
            for r in regs:
                seen[np.asarray(r.translation, float).tobytes()] = r.residual
            return regs

        return wrapped

    pose.register_many = recording(pose.register_many)
    pose.check_flips = recording(pose.check_flips)
    original_call = pose.Pose6Detector.__call__

    def call(self, boxes, local_point_sets=None, hints=None, view=None):  # noqa: ANN001, ANN202
        started = time.process_time()
        out = original_call(self, boxes, local_point_sets, hints, view)
        seen[b"cpu"] = seen.get(b"cpu", 0.0) + time.process_time() - started
        return out

    pose.Pose6Detector.__call__ = call
    return seen


def _leave_out(steps: list[str]) -> None:
    from lpmtool.perception import recognition, registration

    keep = lambda cands, fits, models, view=None: list(fits)  # noqa: E731
    for step in steps:
        if step == "flips":
            registration._flip = keep
        elif step == "global":
            registration._global = keep
        elif step == "free_space":
            registration.View.free_space = lambda self, *a: 0.0
        elif step == "override":
            recognition.override_shape = lambda answers, *a: answers
        else:
            raise SystemExit(f"--without: unknown step {step!r} (flips, global, free_space, override)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default=",".join(f"pile{90000 + i}" for i in range(30)))
    ap.add_argument("--mm", type=float, default=5.0)
    ap.add_argument("--deg", type=float, default=5.0)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--without", default="", help="steps to leave out: flips, global, free_space, override")
    args = ap.parse_args()
    _leave_out([w for w in args.without.split(",") if w])
    from lpmtool import world
    from lpmtool.evaluation.matching import match_objects
    from lpmtool.evaluation.perception import PerceptionScores
    from lpmtool.evaluation.pose import rotation_error_deg
    from lpmtool.perception import Pipeline
    from lpmtool.perception.registration import RESTART_RESIDUAL
    from lpmtool.rotations import quaternion_matrix

    residuals = _recorded_residuals()
    pipeline = Pipeline()
    rows, pose_s, total_s = [], [], []
    scores = PerceptionScores()  # the figures of `lpmtool perception eval` on the same world models
    for sid in args.scenes.split(","):
        obs, truth = world.get_observation(sid), world.get_ground_truth(sid)
        residuals[b"cpu"] = 0.0
        started = time.process_time()
        wm = pipeline.perceive(obs, "complete")
        total_s.append(time.process_time() - started)
        pose_s.append(residuals[b"cpu"])
        scores.add_scene(wm, truth, obs.camera)
        mask = np.asarray(truth.instance_mask).ravel()
        visible = np.bincount(mask + 1, minlength=len(truth.objects) + 1)[1:]
        for cid, tid in sorted(match_objects(wm, truth).items()):
            o = wm.object(cid)
            if not o.has("orientation"):
                continue
            k = next(i for i, t in enumerate(truth.objects) if t.id == tid)
            t = truth.objects[k]
            owners = mask[o.pixels]
            mm = float(np.linalg.norm(np.asarray(o.get("position")) - np.asarray(t.position)) * 1000)
            deg = rotation_error_deg(o.get("orientation"), t.orientation, t.kind)
            tilt = math.degrees(math.acos(float(np.clip(quaternion_matrix(t.orientation)[2, 2], -1, 1))))
            res = residuals.get(np.asarray(o.get("position"), float).tobytes())
            row = {"scene": sid, "id": cid, "true": tid, "kind": t.kind, "model": o.get("pose_model"),
                   "label": o.get("label"), "mm": round(mm, 1), "deg": None if deg is None else round(deg, 1),
                   "tilt": round(tilt), "residual_mm": None if res is None else round(res * 1000, 2),
                   "purity": round(float(np.mean(owners == k)), 2),
                   "coverage": round(float(np.sum(owners == k) / max(1, visible[k])), 2)}
            wrong = mm > args.mm or (deg is not None and deg > args.deg)
            if wrong:
                row["cause"] = ("mixed" if row["purity"] < PURE else "partial" if row["coverage"] < WHOLE
                                else "wrong_model" if row["model"] != t.kind
                                else "poor_fit" if res is None or res > RESTART_RESIDUAL else "good_fit")
            rows.append(row)
    wrong = [r for r in rows if "cause" in r]
    causes = Counter(r["cause"] for r in wrong)
    table = scores.table()
    pose_table = table["pose"]
    summary = {"posed": len(rows), "wrong": len(wrong), "without": args.without,
               "eval": {"bop": pose_table["bop"], "translation_mm": pose_table["translation_mm"],
                        "rotation_deg": pose_table["rotation_deg"], "add_s_mm": pose_table["add_s_mm"],
                        **{k: round(v["accuracy"], 4) for k, v in table["families"].items() if k in ("ld", "gd")}},
               "residual_over_1mm": sum(1 for r in rows if r["residual_mm"] is not None and r["residual_mm"] > 1), "causes": {c: causes.get(c, 0) for c in CAUSES},
               "wrong_by_kind": dict(Counter(r["kind"] for r in wrong).most_common()),
               "p90_mm": round(float(np.percentile([r["mm"] for r in rows], 90)), 1),
               "p90_deg": round(float(np.percentile([r["deg"] for r in rows if r["deg"] is not None], 90)), 1),
               "median_pose_cpu_s": round(float(np.median(pose_s)), 3), "median_perception_cpu_s": round(float(np.median(total_s)), 3)}
    if args.json:
        print(json.dumps({**summary, "wrong_poses": wrong}))
        return
    for r in wrong:
        print(" ".join(f"{k}={v}" for k, v in r.items()))
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
