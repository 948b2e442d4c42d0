"""Match perceived candidates to true objects by pixel overlap, and score the segmentation.

A candidate is matched to the true object that owns the majority of its pixels, when that object owns at least
`MIN_OWNED` of them (otherwise the candidate is *spurious*: mostly table, background or a mix). Segmentation
figures over the *visible* true objects (at least `MIN_VISIBLE` pixels in the render):

- **found**: a matched candidate covers at least `MIN_COVERED` of the object's visible pixels (summed over the
  candidates matched to it);
- **split**: two or more candidates, each owning at least `SPLIT_SHARE` of the object's visible pixels, are
  matched to it;
- **merged**: the object has at least `MERGE_SHARE` of its visible pixels inside a candidate matched to
  another object;
- **fragments**: the candidates beyond the first matched to one object, whatever their share (a bottle's cap
  cut off its body is not a split, too small a share, but is a second object in the world model, and a
  question then asks which of the two is meant).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

MIN_OWNED = 0.5
MIN_VISIBLE = 150
MIN_COVERED = 0.5
SPLIT_SHARE = 0.15
MERGE_SHARE = 0.3


def _overlaps(world_model, ground_truth) -> tuple[dict[str, np.ndarray], np.ndarray]:
    mask = np.asarray(ground_truth.instance_mask).ravel()
    n = len(ground_truth.objects)
    per_candidate = {}
    for o in world_model.objects:
        if o.pixels is None:
            raise ValueError(f"candidate {o.id} has no pixels: match a world model straight from the pipeline")
        owners = mask[o.pixels]
        per_candidate[o.id] = np.bincount(owners + 1, minlength=n + 1)  # index 0 = background / table
    visible = np.bincount(mask + 1, minlength=n + 1)[1:]
    return per_candidate, visible


def match_objects(world_model, ground_truth) -> dict[str, str]:
    """Candidate id -> true object id, for candidates whose pixels are mostly (≥ 50%) one true object."""
    per_candidate, _ = _overlaps(world_model, ground_truth)
    out = {}
    for cid, counts in per_candidate.items():
        k = int(np.argmax(counts[1:])) if len(counts) > 1 else 0
        if len(counts) > 1 and counts[k + 1] >= MIN_OWNED * counts.sum() and counts[k + 1] > 0:
            out[cid] = ground_truth.objects[k].id
    return out


@dataclass
class SegmentationScore:
    visible: int = 0
    found: int = 0
    merged: int = 0
    split: int = 0
    spurious: int = 0
    fragments: int = 0
    candidates: int = 0
    missed_ids: list[str] = field(default_factory=list)
    merged_ids: list[str] = field(default_factory=list)
    split_ids: list[str] = field(default_factory=list)

    def __iadd__(self, other: SegmentationScore) -> SegmentationScore:
        for k in ("visible", "found", "merged", "split", "spurious", "fragments", "candidates"):
            setattr(self, k, getattr(self, k) + getattr(other, k))
        for k in ("missed_ids", "merged_ids", "split_ids"):
            getattr(self, k).extend(getattr(other, k))
        return self

    def rates(self) -> dict[str, float]:
        v = max(self.visible, 1)
        return {"found": self.found / v, "merged": self.merged / v, "split": self.split / v,
                "spurious_per_scene_candidate": self.spurious / max(self.candidates, 1)}

    def to_dict(self) -> dict:
        return {**asdict(self), "rates": self.rates()}


def score_segmentation(world_model, ground_truth, scene: str = "") -> SegmentationScore:
    """Found / merged / split / spurious counts of a world model holding every candidate (complete mode)."""
    per_candidate, visible = _overlaps(world_model, ground_truth)
    matches = match_objects(world_model, ground_truth)
    index = {o.id: i for i, o in enumerate(ground_truth.objects)}
    score = SegmentationScore(candidates=len(per_candidate))
    score.spurious = sum(1 for cid in per_candidate if cid not in matches)
    score.fragments = len(matches) - len(set(matches.values()))
    prefix = f"{scene}:" if scene else ""
    for i, t in enumerate(ground_truth.objects):
        if visible[i] < MIN_VISIBLE:
            continue
        score.visible += 1
        mine = [cid for cid, tid in matches.items() if tid == t.id]
        covered = sum(per_candidate[c][i + 1] for c in mine)
        if covered >= MIN_COVERED * visible[i]:
            score.found += 1
        else:
            score.missed_ids.append(prefix + t.id)
        if sum(1 for c in mine if per_candidate[c][i + 1] >= SPLIT_SHARE * visible[i]) >= 2:
            score.split += 1
            score.split_ids.append(prefix + t.id)
        lost = sum(per_candidate[c][i + 1] for c, tid in matches.items() if index[tid] != i)
        if lost >= MERGE_SHARE * visible[i]:
            score.merged += 1
            score.merged_ids.append(prefix + t.id)
    return score


class TrueIds:
    """World-model id -> matched ground-truth id, for the front ends that display or score (never for a model).

    Pass one to `lpmtool.grounder.Grounder.ground(..., true_ids=...)`. Each scene's ground truth (instance mask
    and object table) is read once and kept, so a session that grounds many instructions in one scene pays for
    it once. A scene without ground truth (a real frame: `scene` None) maps every object to None.
    """

    def __init__(self) -> None:
        self._truths: dict[str, object] = {}

    def ground_truth(self, scene: str) -> object:
        """The scene's ground truth (an id or a spec path), read on first use."""
        key = str(scene)
        if key not in self._truths:
            from lpmtool.world import get_ground_truth

            self._truths[key] = get_ground_truth(scene)
        return self._truths[key]

    def __call__(self, world_model, scene: str | None) -> dict[str, str | None]:
        if scene is None:
            return {o.id: None for o in world_model.objects}
        mapping = match_objects(world_model, self.ground_truth(scene))
        return {o.id: mapping.get(o.id) for o in world_model.objects}
