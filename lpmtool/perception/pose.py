"""Pose elements ``pd:*``: 3-DOF position and 6-DOF position + orientation.

``pd:3dof`` is the centroid of the visible points in x, y; its height is half the object's top height, since the
object rests on the table (the visible points' mean height is biased towards the top faces the camera sees).
``pd:6dof`` takes the centre and the rotation of the upright oriented box (`bbox.oriented_box`), the rotation as
a quaternion (x, y, z, w) about the table normal.
"""

from __future__ import annotations

import numpy as np

from lpmtool.perception.bbox import OrientedBox


def yaw_quaternion(yaw: float) -> np.ndarray:
    return np.array([0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)])


class Pose3Detector:
    """``pd:3dof``: property ``position``."""

    def __call__(self, local_point_sets) -> list[dict]:
        out = []
        for p in local_point_sets:
            c = p.mean(axis=0)
            out.append({"position": np.array([c[0], c[1], 0.5 * float(p[:, 2].max())])})
        return out


class Pose6Detector:
    """``pd:6dof``: properties ``position`` (box centre) and ``orientation`` (quaternion x, y, z, w)."""

    def __call__(self, boxes: list[OrientedBox]) -> list[dict]:
        return [{"position": b.center.copy(), "orientation": yaw_quaternion(b.yaw)} for b in boxes]
