"""The training examples of the SG (`lpmtool.training.sg_examples`): its default pipeline remembers the last
observation, and that memory must not change a single world model the SG learns from."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.slow


def _canonical(value):
    if isinstance(value, np.ndarray):
        return ("array", value.shape, np.round(value, 9).tobytes())
    if isinstance(value, dict):
        return tuple(sorted((k, _canonical(v)) for k, v in value.items()))
    if isinstance(value, list | tuple):
        return tuple(_canonical(v) for v in value)
    if isinstance(value, float):
        return round(value, 9)
    return value


def _content(examples):
    return [(str(phrases), tuple(wm.configuration), task,
             [(o.id, _canonical(o.properties), _canonical(o.provenance)) for o in wm.objects])
            for phrases, wm, task in examples]


def test_a_remembering_pipeline_gives_the_world_models_of_a_forgetting_one():
    from lpmtool.corpus import load_corpus
    from lpmtool.perception import Pipeline
    from lpmtool.training import sg_examples

    instructions = [i for i in load_corpus().instructions if i.scene in ("scene01", "scene02")][:14]
    remembering = Pipeline(remember=True)
    default = sg_examples(instructions, sg_world="both")  # the default pipeline remembers
    remembered = sg_examples(instructions, sg_world="both", pipeline=remembering)
    forgotten = sg_examples(instructions, sg_world="both", pipeline=Pipeline(remember=False))
    assert len(default) == len(forgotten) == 28
    assert _content(default) == _content(remembered) == _content(forgotten)
    assert remembering._session is not None  # the memory was used: it holds the last scene's observation
