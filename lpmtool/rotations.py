"""Rotations: the one quaternion -> matrix conversion of the package.

Quaternions are ``(x, y, z, w)``, scalar last, as PyBullet, the scene specs, the ground truth and perception's
``orientation`` write them (and as `scipy.spatial.transform.Rotation.from_quat` reads them). The matrix is the
closed form of the unit quaternion, not normalised first, so a stored quaternion gives bit for bit the matrix it
always gave (renders, scores and the planner's footprints unchanged).
"""

from __future__ import annotations

import numpy as np


def quaternion_matrix(q) -> np.ndarray:  # noqa: ANN001 - any sequence of four numbers
    """The 3×3 rotation matrix of the unit quaternion ``q = (x, y, z, w)``."""
    x, y, z, w = (float(v) for v in q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
