"""Region elements ``rd:*``: which third of the table (robot's view) a candidate's footprint centre lies in.

The table's y extent comes from segmentation (the fitted plane's inliers); +y is the robot's left, so the third
with the largest y is ``left``, the smallest ``right``, the middle one ``center``.
"""

from __future__ import annotations

from lpmtool.perception.bbox import Extent
from lpmtool.perception.pose import footprint_centre


def region_of(y: float, y_range: tuple[float, float]) -> str:
    lo, hi = y_range
    third = (hi - lo) / 3.0
    if y >= hi - third:
        return "left"
    if y < lo + third:
        return "right"
    return "center"


class RegionDetector:
    """Labels candidates with ``region`` from their footprint centre's y in the table frame (see `pose`)."""

    def __call__(self, local_point_sets, y_range: tuple[float, float],
                 extents: list[Extent] | None = None) -> list[dict]:
        extents = extents or [None] * len(local_point_sets)
        return [{"region": region_of(float(footprint_centre(p, e)[1]), y_range)}
                for p, e in zip(local_point_sets, extents, strict=True)]
