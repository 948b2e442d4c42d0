"""Accuracy floors for the shipped models (lpmtool/data/models/): a fall from 100% to 60% fails here.

The LPM must infer the gold root perceptual symbols of at least 95% of the corpus; the SG, through the chain's
last step on each corpus scene's complete world model, the gold planning constraints of at least 94%; on a
small subset of the generated benchmark (scenes the models never saw, with absent and ambiguous references) at
least 90% of the answers must be right (status, constraints, and every clarifying alternative grounding to its
candidate). The instructions the small CI models of test_grounding_semantics get wrong are asserted here, on
the production models, instead of turning into xfail there. Each scene is perceived once (complete).
"""

from __future__ import annotations

import pytest

from lpmtool.evaluation.matching import TrueIds
from lpmtool.paths import PACKAGE_DIR
from lpmtool.symbols import parse_task_symbol

pytestmark = pytest.mark.slow

LPM_FLOOR, SG_FLOOR, GENERALIZATION_FLOOR = 0.95, 0.94, 0.90
BENCH_SCENES = 3  # generated benchmark scenes (about 55 instructions)


@pytest.fixture(scope="module")
def shipped():
    from lpmtool.grounder import Grounder

    return Grounder(PACKAGE_DIR / "data" / "models", grammar="paper")


@pytest.fixture(scope="module")
def corpus():
    from lpmtool.corpus import load_corpus

    return load_corpus()


def _complete(grounder, scene, cache={}):  # noqa: B006 - one complete world model per scene and process
    key = (id(grounder), str(scene))
    if key not in cache:
        observation = grounder.observation(scene)
        cache[key] = observation, grounder.pipeline.perceive(observation, "complete")
    return cache[key]


def _true_constraints(result) -> list[str]:
    return sorted(parse_task_symbol(c).renamed(lambda o: result.true_id(o) or f"?{o}").name
                  for c in result.constraints)


def test_the_lpm_infers_the_gold_configuration_of_the_corpus(shipped, corpus):
    right = [set(shipped.lpm.infer(i.phrases).root) == set(i.root_perceptual) for i in corpus.instructions]
    assert len(right) == 100 and sum(right) / len(right) >= LPM_FLOOR


def test_the_sg_grounds_the_corpus_on_complete_world_models(shipped, corpus):
    true_ids, right = TrueIds(), []
    for ins in corpus.instructions:
        observation, world_model = _complete(shipped, ins.scene)
        r = shipped.ground_world(ins.phrases, world_model, observation=observation, complete=True,
                                 true_ids=true_ids, truth=ins.scene)
        right.append(r.status == "grounded" and _true_constraints(r) == sorted(ins.constraints))
    assert len(right) == 100 and sum(right) / len(right) >= SG_FLOOR


def test_a_generalization_subset(shipped):
    from lpmtool.corpus.generated import generated_corpus
    from lpmtool.experiments.generalization import GeneralizationResults, _score

    bench = generated_corpus("bench", n_scenes=BENCH_SCENES).instructions
    true_ids, res, right = TrueIds(), GeneralizationResults(held_out=()), []
    for ins in bench:
        observation, world_model = _complete(shipped, ins.spec)
        r = shipped.ground_world(ins.phrases, world_model, observation=observation, complete=True,
                                 true_ids=true_ids, truth=str(ins.spec))
        right.append(_score(ins, r, shipped, res)[0])
    assert len(right) >= 40 and {i.status for i in bench} == {"grounded", "ambiguous", "nothing"}
    assert sum(right) / len(right) >= GENERALIZATION_FLOOR


@pytest.mark.parametrize("scene, text, complete", [
    ("scene03", "pick up the cube that is on your left", True),
    ("scene01", "pick up the cube that is on your right", False),
    ("scene01", "pick up the cube that is on your right", True),
])
def test_what_the_small_ci_models_miss_the_shipped_ones_get_right(shipped, scene, text, complete):
    from test_grounding_semantics import _gold

    status, constraints = _gold(scene, text)
    r = shipped.ground(scene, text, complete=complete, true_ids=TrueIds())
    assert (r.status, _true_constraints(r)) == (status, sorted(constraints))
