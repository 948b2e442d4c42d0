"""Clutter scenes: objects dropped in random orientations and settled by PyBullet, stored with their poses."""

from __future__ import annotations

import numpy as np
import pytest

from lpmtool import world
from lpmtool.errors import BadInput
from lpmtool.world.generate import generate_clutter_spec
from lpmtool.world.spec import parse_spec


@pytest.fixture(scope="module")
def small_pile():
    return generate_clutter_spec(6, seed=11, scene_id="pile6")


def _tilt_deg(q) -> float:
    x, y, _, _ = q
    return float(np.degrees(np.arccos(np.clip(abs(1 - 2 * (x * x + y * y)), -1, 1))))


def test_a_pile_is_settled_with_full_poses(small_pile):
    spec = small_pile
    assert len(spec.objects) == 6
    assert all(o.z is not None and o.orientation is not None for o in spec.objects)
    tilts = [_tilt_deg(o.orientation) for o in spec.objects]
    assert max(tilts) > 20  # lying or leaning, not all upright
    assert parse_spec(spec.to_dict(), "again") == spec  # the settled poses round-trip through the format


def test_rendering_a_pile_keeps_its_settled_poses(small_pile):
    _, truth = world.render(small_pile)
    for o, t in zip(small_pile.objects, truth.objects, strict=True):
        assert np.linalg.norm(np.asarray(t.position) - [o.x, o.y, o.z]) < 0.005, o.id


def test_the_committed_clutter_scenes_hold_15_to_20_objects():
    sizes = [len(world.load_spec(f"clutter{i:02d}").objects) for i in range(1, 6)]
    assert sizes == [15, 16, 17, 18, 20]
    assert "clutter01" not in world.list_scenes()  # the corpus scenes stay the 10 of the paper


def test_a_settled_pose_needs_both_height_and_orientation():
    raw = {"id": "x", "table": {"size": [0.7, 1.0]},
           "objects": [{"id": "o1", "kind": "cube", "color": "red", "position": [0, 0], "z": 0.03}]}
    with pytest.raises(BadInput, match="both 'z' and 'orientation'"):
        parse_spec(raw, "x")
    raw["objects"][0]["orientation"] = [0, 0, 0, 2.0]
    with pytest.raises(BadInput, match="unit quaternion"):
        parse_spec(raw, "x")
