"""The label network on a validation set of its own: crops of generated scenes no model trains or is tested on.

The scenes are generated from seed base 300,000 (training uses 100,000 on, the generalization benchmark its own
"bench" scenes), segmented as rendered and through the Kinect-like noise model, exactly like the training crops
but without occlusion augmentation (`training_crops(..., occluded=0)`: only what segmentation gives). Prints
each model's accuracy, the confusion among the four object kinds (and the YCB labels as one column), and how
many of each kind's errors are partly visible objects (fewer than 60% of the visible pixels of that kind's
90th percentile).

    .venv/bin/python benchmarks/label_validation.py [MODEL.npz ...] [--scenes 80] [--cache FILE]

Without a model path: the label model of the models folder (``$LPMTOOL_MODELS`` or models/). Rendering 80 scenes
takes about a minute of CPU; ``--cache`` keeps the set in a pickle for the next run.
"""

from __future__ import annotations

import argparse
import pickle
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

VALIDATION_SEED_BASE = 300_000
KINDS = ("cube", "ball", "cup", "gear")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="*", type=Path)
    ap.add_argument("--scenes", type=int, default=80)
    ap.add_argument("--cache", type=Path, help="pickle of the validation set (written when missing)")
    args = ap.parse_args()
    import numpy as np

    from lpmtool.evaluation.label_training import training_crops
    from lpmtool.perception.label import CLASSES, LabelClassifier, default_model_path

    if args.cache and args.cache.exists():
        data = pickle.loads(args.cache.read_bytes())
    else:
        data = training_crops(args.scenes, seed=0, seed_base=VALIDATION_SEED_BASE, occluded=0.0)
        if args.cache:
            args.cache.write_bytes(pickle.dumps(data))
    y = np.asarray(data.labels)

    def column(label: str) -> str:
        return label if label in KINDS else "ycb"

    for path in args.models or [default_model_path()]:
        model = LabelClassifier.load(path)
        proba = model.predict_proba(data.crops, data.shapes, data.heights if model.uses_height else None)
        pred = np.array([CLASSES[i] for i in proba.argmax(1)])
        ok = pred == y
        print(f"{path}: accuracy {ok.mean():.4f} ({(~ok).sum()} wrong of {len(y)} crops, {data.info['scenes']} "
              f"scenes from seed {VALIDATION_SEED_BASE})")
        print("   true \\ predicted" + "".join(f"{c:>6}" for c in (*KINDS, "ycb")))
        for kind in (*KINDS, "ycb"):
            rows = np.array([column(v) == kind for v in y])
            got = np.array([column(v) for v in pred[rows]])
            print(f"   {kind:>17}" + "".join(f"{(got == c).sum():>6}" for c in (*KINDS, "ycb")))
        ycb = np.array([column(v) == "ycb" for v in y]) & np.array([column(v) == "ycb" for v in pred])
        print(f"   a YCB label (or other) taken for another: {int(((~ok) & ycb).sum())}")
        for kind in KINDS:
            rows = y == kind
            partial = data.visible[rows] < 0.6 * np.percentile(data.visible[rows], 90)
            print(f"   {kind}: {int((~ok[rows]).sum())} wrong, {int(((~ok[rows]) & partial).sum())} of them partly "
                  f"visible ({int(partial.sum())} of {int(rows.sum())} crops are)")


if __name__ == "__main__":
    main()
