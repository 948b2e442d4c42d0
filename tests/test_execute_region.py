"""A put into a region: the planner's spot (hand-made world models, no simulator), and the judge's check."""

from __future__ import annotations

import numpy as np
import pytest

from lpmtool.execute.plan import CLEAR, PlanError, footprint, plan, region_bounds


def _wm(*objects):
    from lpmtool.world_model import PerceivedObject, WorldModel

    return WorldModel("hand-made", [PerceivedObject(i, dict(p)) for i, p in objects], ["pd:3dof"])


def test_region_bounds_split_the_table_in_thirds_with_left_at_plus_y():
    assert region_bounds("left")[0] == pytest.approx(1 / 6) and region_bounds("right")[1] == pytest.approx(-1 / 6)
    assert region_bounds("center") == pytest.approx((-1 / 6, 1 / 6))


@pytest.mark.parametrize("region", ["left", "center", "right"])
def test_a_region_place_releases_in_that_third_clear_of_everything(region):
    ball = {"position": [0.1, -0.3, 0.07], "label": "soccer_ball"}
    cans = [(f"c{k}", {"position": [x, y, 0.0695], "label": "master_chef_can"})
            for k, (x, y) in enumerate([(0.0, 0.0), (0.0, 0.33), (0.0, -0.05), (-0.1, 0.3)], start=2)]
    wm = _wm(("c1", ball), *cans)
    steps = plan(wm, [f"constraint:place(c1,in,region:{region})"])
    pick, place = steps
    assert pick.action == "pick" and place.action == "place" and place.landmark == f"region:{region}"
    lo, hi = region_bounds(region)
    held = footprint(wm, "c1")
    centre = np.asarray(place.target[:2]) - (np.asarray(pick.grasp[:2]) - held.centre[:2])
    assert lo < centre[1] < hi
    spot = held.outline(centre)
    for cid, _ in cans:
        assert spot.clearance(footprint(wm, cid).outline()) >= CLEAR - 1e-3
    assert place.alternatives  # more free spots, should the first be touched on the way down


def test_a_full_region_is_a_plan_error():
    # the middle third covered by boxes 0.1 m apart: no free spot for a ball
    boxes = [(f"b{i}_{j}", {"aabb": [[x - 0.05, y - 0.05, 0.0], [x + 0.05, y + 0.05, 0.1]]})
             for i, x in enumerate(np.arange(-0.3, 0.31, 0.1)) for j, y in enumerate(np.arange(-0.15, 0.16, 0.1))]
    wm = _wm(("c1", {"position": [0.1, -0.35, 0.07], "label": "soccer_ball"}), *boxes)
    with pytest.raises(PlanError, match="no free spot in the center of the table for c1"):
        plan(wm, ["constraint:place(c1,in,region:center)"])
