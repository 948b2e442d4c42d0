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
"""

from __future__ import annotations

import argparse
import json
import math
import sys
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
    original = pose.register_many

    def recording(problems, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN202
        regs = original(problems, *args, **kwargs)
        for r in regs:
            seen[np.asarray(r.translation, float).tobytes()] = r.residual
        return regs

    pose.register_many = recording
    original_call = pose.Pose6Detector.__call__

    def call(self, boxes, local_point_sets=None, hints=None, view=None):  # noqa: ANN001, ANN202
        for hint in hints or []:
            for f in hint.get("fits", {}).values():
                seen[np.asarray(f.translation, float).tobytes()] = f.residual
        out = original_call(self, boxes, local_point_sets, hints, view)
        return out

    pose.Pose6Detector.__call__ = call
    return seen


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default=",".join(f"pile{90000 + i}" for i in range(30)))
    ap.add_argument("--mm", type=float, default=5.0)
    ap.add_argument("--deg", type=float, default=5.0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    from lpmtool import world
    from lpmtool.evaluation.matching import match_objects
    from lpmtool.evaluation.pose import rotation_error_deg
    from lpmtool.perception import Pipeline
    from lpmtool.perception.registration import RESTART_RESIDUAL
    from lpmtool.rotations import quaternion_matrix

    residuals = _recorded_residuals()
    pipeline = Pipeline()
    rows, pose_s, total_s = [], [], []
    for sid in args.scenes.split(","):
        obs, truth = world.get_observation(sid), world.get_ground_truth(sid)
        wm = pipeline.perceive(obs, "complete")
        pose_s.append(wm.timings.get("pose_s", 0.0))
        total_s.append(wm.timings["total_s"])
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
    summary = {"posed": len(rows), "wrong": len(wrong), "causes": {c: causes.get(c, 0) for c in CAUSES},
               "wrong_by_kind": dict(Counter(r["kind"] for r in wrong).most_common()),
               "p90_mm": round(float(np.percentile([r["mm"] for r in rows], 90)), 1),
               "p90_deg": round(float(np.percentile([r["deg"] for r in rows if r["deg"] is not None], 90)), 1),
               "median_pose_s": round(float(np.median(pose_s)), 3), "median_total_s": round(float(np.median(total_s)), 3)}
    if args.json:
        print(json.dumps({**summary, "wrong_poses": wrong}))
        return
    for r in wrong:
        print(" ".join(f"{k}={v}" for k, v in r.items()))
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
