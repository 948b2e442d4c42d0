"""Segmentation separates touching objects (colour edges on concave creases, `perception.separation`) and leaves
objects standing apart exactly as they were."""

from __future__ import annotations

import numpy as np
import pytest
from _perception_synth import BLUE, GREEN, RED, YELLOW, Prim, SynthScene, demo_scene, render

from lpmtool.perception.segmentation import segment


def _owners(seg, mask) -> list[int]:
    flat = mask.ravel()
    return sorted(int(np.bincount(flat[c.pixels] + 1).argmax()) - 1 for c in seg.candidates)


def _touching(second_color) -> SynthScene:
    # a low red box pressed against the front face of a tall box: the low box's top meets the tall box's face
    # in a concave crease with no depth step, so depth links join them
    return SynthScene(width=640, height=480, prims=[Prim("box", (-0.03, 0.0), (0.06, 0.08, 0.04), RED),
                             Prim("box", (0.04, 0.0), (0.08, 0.1, 0.1), second_color)])


def test_a_touching_pair_of_two_colours_is_separated():
    obs, mask = render(_touching(GREEN))
    assert len(segment(obs, {"separate": 0}).candidates) == 1  # depth alone merges them
    seg = segment(obs)
    assert _owners(seg, mask) == [0, 1]
    for c in seg.candidates:  # each candidate is (almost) one object's pixels
        flat = mask.ravel()[c.pixels]
        assert np.bincount(flat + 1).max() >= 0.97 * len(c.pixels)


def test_a_colour_change_on_a_flat_face_is_no_boundary():
    # a box whose top carries a yellow band: no crease, one object
    obs, mask = render(SynthScene(prims=[Prim("box", (0.0, 0.0), (0.08, 0.12, 0.06), GREEN)]))
    rgb = obs.rgb.copy()
    top = (mask == 0) & (np.arange(obs.rgb.shape[1])[None, :] % 40 < 12)
    rgb[top] = YELLOW
    from dataclasses import replace

    seg = segment(replace(obs, rgb=rgb))
    assert len(seg.candidates) == 1


def test_a_touching_pair_of_one_colour_is_separated_at_its_deep_crease():
    # the crease where the low box's top meets the tall box's face is a boundary whatever the colours; the
    # grown boundary (`seal`) closes the pixels where the crease test fails along the contact
    obs, mask = render(_touching(RED))
    assert len(segment(obs, {"seal": 0}).candidates) == 1
    seg = segment(obs)
    assert _owners(seg, mask) == [0, 1]
    for c in seg.candidates:
        assert np.bincount(mask.ravel()[c.pixels] + 1).max() >= 0.97 * len(c.pixels)


@pytest.mark.parametrize("scene", [demo_scene()])
def test_objects_apart_segment_as_without_separation(scene):
    obs, _ = render(scene)
    before, after = segment(obs, {"separate": 0}), segment(obs)
    assert [c.id for c in before.candidates] == [c.id for c in after.candidates]
    assert all(np.array_equal(a.pixels, b.pixels) for a, b in zip(before.candidates, after.candidates, strict=True))


def test_the_tidy_corpus_scenes_segment_as_without_separation():
    """Issue 25.6: the 10 corpus scenes (objects standing apart) keep every candidate's pixels, hence their
    172/172 found and every element's output."""
    from lpmtool import world

    for sid in world.list_scenes():
        obs = world.get_observation(sid)
        before, after = segment(obs, {"separate": 0, "join_fragments": 0}), segment(obs)
        assert len(before.candidates) == len(after.candidates), sid
        assert all(np.array_equal(a.pixels, b.pixels) for a, b in zip(before.candidates, after.candidates,
                                                                       strict=True)), sid


def _behind_a_can(*far) -> SynthScene:
    return SynthScene(width=640, height=480, prims=[*far, Prim("cylinder", (-0.06, 0.0), (0.035, 0.25), RED)])


def test_an_occluded_object_is_kept_whole():
    # a box of the crackers box's size lying behind a tall can, which hides its middle: two depth components
    obs, mask = render(_behind_a_can(Prim("box", (0.08, 0.0), (0.16, 0.21, 0.06), BLUE)))
    apart = segment(obs, {"join_occluded": 0})
    assert _owners(apart, mask) == [0, 0, 1]
    seg = segment(obs, {"join_occluded": 1})  # (off by default: `perception.occlusion` says why)
    assert _owners(seg, mask) == [0, 1]
    parts = [c.pixels for c in apart.candidates if np.bincount(mask.ravel()[c.pixels] + 1).argmax() == 1]
    box = next(c for c in seg.candidates if np.bincount(mask.ravel()[c.pixels] + 1).argmax() == 1)
    assert np.array_equal(box.pixels, np.sort(np.concatenate(parts)))  # both parts, in one candidate


def test_two_objects_alike_behind_one_are_not_joined():
    # two blue cubes on either side behind the can: alike and hidden between, but no catalogue model is that long
    obs, mask = render(_behind_a_can(Prim("box", (0.08, 0.09), (0.05, 0.05, 0.05), BLUE),
                                     Prim("box", (0.08, -0.09), (0.05, 0.05, 0.05), BLUE)))
    assert _owners(segment(obs, {"join_occluded": 1}), mask) == [0, 1, 2]


def test_a_depth_step_under_the_link_distance_across_a_colour_edge_separates():
    """Benchmark pile pile90018: a yellow gear lies against a white cube a few millimetres off it; depth links
    join them, the step at the gear's silhouette (`_neighbour_jump`) with the colour edge separates them."""
    from lpmtool import world
    from lpmtool.evaluation.matching import score_segmentation
    from lpmtool.perception.segmentation import segment as seg_of

    class _WM:  # a world model's shape for the scorer: objects with pixels
        def __init__(self, seg):
            self.objects = seg.candidates

    obs, truth = world.get_observation("pile90018"), world.get_ground_truth("pile90018")
    merged = {i.split(":")[-1] for i in score_segmentation(_WM(seg_of(obs, {"jump": 1.0})), truth).merged_ids}
    assert "o4" in merged
    score = score_segmentation(_WM(seg_of(obs)), truth)
    assert "o4" not in {i.split(":")[-1] for i in score.merged_ids}
    assert "pile90018:o4" not in score.missed_ids


def test_a_bottle_cap_cut_off_by_a_depth_step_joins_its_bottle():
    """Benchmark pile pile90005: the mustard bottle's red cap is a depth component of its own; the mustard
    model that explains the body explains body and cap together (`occlusion.explains_fragment`), so the
    bottle is one candidate, yellow, and no red candidate is left on it."""
    from lpmtool import world
    from lpmtool.perception.color import ColorDetector

    obs, truth = world.get_observation("pile90005"), world.get_ground_truth("pile90005")
    index = [o.id for o in truth.objects].index("o3")
    assert truth.objects[index].kind == "mustard_sauce_bottle"
    flat = truth.instance_mask.ravel()

    def on_bottle(seg):
        return [c for c in seg.candidates if np.bincount(flat[c.pixels] + 1).argmax() - 1 == index]

    apart = on_bottle(segment(obs, {"join_fragments": 0}))
    assert len(apart) == 2
    assert "red" in [r["color"] for r in ColorDetector()(obs.rgb, [c.pixels for c in apart])]
    whole = on_bottle(segment(obs))
    assert len(whole) == 1
    assert np.array_equal(whole[0].pixels, np.sort(np.concatenate([c.pixels for c in apart])))
    assert ColorDetector()(obs.rgb, [whole[0].pixels])[0]["color"] == "yellow"


def test_a_small_object_touching_a_bigger_one_is_not_joined_to_it():
    """pile90007: a yellow gear (218 pixels seen) leans on a yellow cube; it is small enough to be tried as a
    fragment, but no model long enough for both explains them together, so it stays its own candidate."""
    from lpmtool import world
    from lpmtool.perception.occlusion import touching_fragments

    obs, truth = world.get_observation("pile90007"), world.get_ground_truth("pile90007")
    ids = [o.id for o in truth.objects]
    gear, cube = ids.index("o11"), ids.index("o6")
    flat = truth.instance_mask.ravel()
    apart = segment(obs, {"join_fragments": 0})
    owner = [np.bincount(flat[c.pixels] + 1).argmax() - 1 for c in apart.candidates]
    tried = {(owner[k], owner[j]) for k, j in touching_fragments(apart.candidates, apart.shape)}
    assert (gear, cube) in tried
    owners = [np.bincount(flat[c.pixels] + 1).argmax() - 1 for c in segment(obs).candidates]
    assert gear in owners and cube in owners


def test_on_a_sensor_frame_the_seal_and_the_depth_step_are_off():
    """scene02 under the RealSense model: noise fakes depth steps and scatters boundary pixels (with them on, a
    split piece of an object changes pixels); the segmentation is the one without them."""
    from lpmtool import world
    from lpmtool.world.noise import apply_noise

    obs = apply_noise(world.get_observation("scene02"), "realsense", 0)
    got, without = segment(obs), segment(obs, {"seal": 0, "jump": 1.0})
    assert len(got.candidates) == len(without.candidates)
    assert all(np.array_equal(a.pixels, b.pixels) for a, b in zip(got.candidates, without.candidates, strict=True))
    from lpmtool.perception.separation import SEPARATION_PARAMS

    assert SEPARATION_PARAMS["seal"] == 1 and SEPARATION_PARAMS["jump"] < 1.0  # on for exact renders
