"""A CI-sized real chain for end-to-end tests: PyBullet scenes, perception, LPM and SG trained on the shipped
corpus plus the first generated training scenes, perceiving with the shipped label network (loaded, not
trained: its recipe takes minutes; `_small_label_model`, a crops-only network fitted on the corpus scenes, serves
the tests that need one trained in-process). Built once per test process."""

from __future__ import annotations

from functools import lru_cache

from lpmtool.world import get_ground_truth

SCENES = ("scene01", "scene02", "scene03", "scene08")
#: The first generated training scenes (`lpmtool.corpus.generated`, built on a fresh clone: ~2.5 s each). Ten
#: since every chain test passes with five, the issue examples of test_grounding_semantics all right with 5, 10
#: or 20 (20 was half the suite's first chain test on a fresh clone).
GENERATED_SCENES = 10


def _small_label_model():
    import numpy as np

    from lpmtool.evaluation.label_training import _candidates_world_model
    from lpmtool.evaluation.matching import match_objects
    from lpmtool.perception.label import LabelClassifier, crops
    from lpmtool.symbols.vocabulary import label_of
    from lpmtool.world import get_observation

    x, y = [], []
    for scene in [f"scene{i:02d}" for i in range(1, 11)]:  # every corpus scene: a few hundred crops
        obs, truth = get_observation(scene), get_ground_truth(scene)
        wm, _ = _candidates_world_model(obs)  # (and the table-frame points, unused: a crops-only net)
        by_id = {o.id: o for o in truth.objects}
        for cand, true in match_objects(wm, truth).items():
            t = by_id[true]
            x.append(crops(obs.rgb, [wm.object(cand).pixels])[0])
            y.append(label_of(t.label, t.kind))
    return LabelClassifier(max_iter=500).fit(np.stack(x), y)


@lru_cache(maxsize=1)
def small_grounder():
    from lpmtool.grounder import Grounder
    from lpmtool.models.lpm import LanguagePerceptionModel
    from lpmtool.models.sg import SymbolGroundingModel
    from lpmtool.paths import PACKAGE_DIR
    from lpmtool.perception import Pipeline
    from lpmtool.perception.label import MODEL_FILE, LabelClassifier
    from lpmtool.training import SG_NEGATIVE_BUDGET, production_instructions, sg_examples

    label = LabelClassifier.load(PACKAGE_DIR / "data" / "models" / MODEL_FILE)  # the shipped network
    pipeline = Pipeline(label_model=label, remember=True)  # as the library's default (training.sg_examples)
    train = production_instructions(generated_scenes=GENERATED_SCENES)
    lpm = LanguagePerceptionModel().fit(train)
    sg = SymbolGroundingModel(negative_budget=SG_NEGATIVE_BUDGET).fit(
        sg_examples(train, sg_world="both", pipeline=pipeline))
    g = Grounder.of(lpm, sg)
    g.pipeline = pipeline
    return g


