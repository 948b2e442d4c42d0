"""Lazy back-projection (a candidate's points are computed when an element first needs them) changes no world
model: Υ* of every corpus instruction's gold configuration, and Υ of every scene, are equal with it on and off."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lpmtool.corpus import load_corpus
from lpmtool.perception import Pipeline
from lpmtool.world import get_observation


@pytest.fixture(scope="module")
def label_model():
    from chain_support import _small_label_model

    return _small_label_model()


def _same(a, b) -> bool:
    if a.candidates != b.candidates or len(a.objects) != len(b.objects):
        return False
    for x, y in zip(a.objects, b.objects, strict=True):
        if json.dumps(x.to_dict(), sort_keys=True) != json.dumps(y.to_dict(), sort_keys=True):
            return False
        if not (np.array_equal(x.pixels, y.pixels) and np.array_equal(x.points, y.points)):
            return False
    return True


def test_world_models_are_equal_with_lazy_points_on_and_off(label_model):
    lazy = Pipeline(label_model=label_model)
    eager = Pipeline(label_model=label_model, segmentation_params={"lazy_points": 0})
    observations: dict[str, object] = {}
    differing = []
    instructions = load_corpus().instructions
    assert len(instructions) == 100
    for ins in instructions:
        if ins.scene not in observations:
            observations[ins.scene] = obs = get_observation(ins.scene)
            if not _same(lazy.perceive(obs, "complete"), eager.perceive(obs, "complete")):
                differing.append((ins.scene, "complete"))
        obs = observations[ins.scene]
        config = list(ins.root_perceptual)
        if not _same(lazy.perceive(obs, config), eager.perceive(obs, config)):
            differing.append((ins.id, config))
    assert differing == []
