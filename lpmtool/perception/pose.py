"""Pose elements ``pd:*``: 3-DOF position and 6-DOF position + orientation.

``pd:3dof`` is the centre of the object's footprint (the middle of the visible points' x and y extent) at half the
object's top height, since the object rests on the table. The plain mean of the visible points is pulled
towards the faces the camera sees (1.4 cm mean error on the corpus scenes, against 0.3 cm for the footprint centre).
``pd:6dof`` registers a catalogue model to the candidate's points (`registration.register`: point-to-plane ICP
seeded by the upright oriented box and its symmetric alternatives) and reports the model's centre and rotation
(quaternion x, y, z, w, of the model frame of `shape_models`: the frame the simulator's bodies use) and which
model it registered (``pose_model``, a catalogue kind). The model is chosen from what perception knows of the
candidate, the same way in complete and adaptive runs:

- a perceived label that names catalogue kinds (a YCB label, or a kind such as ``cup``) -> that kind;
- else a perceived geometry -> the kinds of that geometry (only the gears, blocks, balls and cups when the label
  is ``other``);
- else every kind (gears, blocks, balls and cups only when the label is ``other``);

and among several kinds the seeds whose extent best explains the box are tried, the lowest residual winning.
"""

from __future__ import annotations

import numpy as np

from lpmtool.perception.bbox import Extent, OrientedBox, point_extent
from lpmtool.perception.registration import RESTART_RESIDUAL, View, check_flips, register_many, warm_up
from lpmtool.perception.shape_models import library
from lpmtool.symbols.vocabulary import OTHER_LABEL

#: m: a registration within this residual gives the object's full size (``model_extent``): the registered model's
#: box, hidden parts included (`lpmtool.world_model.PerceivedObject.size`)
FULL_SIZE_RESIDUAL = RESTART_RESIDUAL


def footprint_centre(local_points: np.ndarray, extent: Extent | None = None) -> np.ndarray:
    """Middle of the points' x and y extent, at half their top height (table frame)."""
    lo, hi = extent if extent is not None else point_extent(local_points)
    return np.array([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * float(hi[2])])


def yaw_quaternion(yaw: float) -> np.ndarray:
    return np.array([0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)])


class Pose3Detector:
    """``pd:3dof``: property ``position``. `extents`: each set's `point_extent`, when known."""

    def __call__(self, local_point_sets, extents: list[Extent] | None = None) -> list[dict]:
        extents = extents or [None] * len(local_point_sets)
        return [{"position": footprint_centre(p, e)} for p, e in zip(local_point_sets, extents, strict=True)]


def model_kinds(label: str | None, geometry: str | None) -> list[str]:
    """The catalogue kinds a candidate with this perceived label and geometry (None: not perceived) may be."""
    models = library()
    named = [k for k, m in models.items() if label is not None and label in (m.label, k)]
    if named:
        return named
    pool = [k for k, m in models.items() if label != OTHER_LABEL or m.label is None]
    if geometry is not None:
        pool = [k for k in pool if models[k].geometry == geometry] or pool
    return pool


class Pose6Detector:
    """``pd:6dof``: properties ``position`` (model centre), ``orientation`` (quaternion x, y, z, w),
    ``pose_model`` (the catalogue kind registered) and, when the registration is good (`FULL_SIZE_RESIDUAL`),
    ``model_extent``: the registered model's box in its own frame (m), the object's full size however much of it
    is hidden.

    `hints`: per candidate ``{"label": ..., "geometry": ...}`` as far as perceived (missing keys: not perceived);
    `view`: the camera's (`registration.View`), for the free-space test of flipped fits.
    Without the points, the upright box's centre and yaw are returned (``pose_model`` None).
    """

    def __init__(self) -> None:
        warm_up()  # load the model library and build its k-d trees now, not inside the first perceive's timing

    def __call__(self, boxes: list[OrientedBox], local_point_sets=None, hints: list[dict] | None = None,
                 view: View | None = None) -> list[dict]:
        if local_point_sets is None:
            return [{"position": b.center.copy(), "orientation": yaw_quaternion(b.yaw), "pose_model": None}
                    for b in boxes]
        hints = hints or [{}] * len(boxes)
        every = list(library())
        kinds = [model_kinds(hint.get("label"), hint.get("geometry")) for hint in hints]
        # the label's model evidence already registered this kind (`recognition`): a fit that good is what
        # `register_many` would reach bit for bit before its flips (no fallback, no restart), so it is reused
        # and only flipped (`check_flips`)
        known = [hint.get("fits", {}).get(k[0]) if len(k) == 1 else None for hint, k in zip(hints, kinds, strict=True)]
        known = [f if f is not None and f.residual <= RESTART_RESIDUAL else None for f in known]
        todo = [i for i, f in enumerate(known) if f is None]
        regs = dict(zip(todo, register_many([(local_point_sets[i], boxes[i], kinds[i], every) for i in todo],
                                            view=view), strict=True))
        reused = [i for i, f in enumerate(known) if f is not None]
        regs.update(zip(reused, check_flips([(local_point_sets[i], boxes[i], known[i]) for i in reused], view=view),
                        strict=True))
        out = []
        for i in range(len(boxes)):
            props = {"position": regs[i].translation, "orientation": regs[i].quaternion, "pose_model": regs[i].kind}
            if regs[i].residual <= FULL_SIZE_RESIDUAL:
                props["model_extent"] = regs[i].extent
            out.append(props)
        return out
