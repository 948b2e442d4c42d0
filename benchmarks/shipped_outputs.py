"""Write the outputs of the models in a folder over the corpus (the LPM on every instruction, the label network's
scores and the SG on the complete world models of the given scenes): the fixture that pins the shipped models,
`tests/fixtures/shipped_model_outputs.json`. Run it after `lpmtool train --ship`:

    python benchmarks/shipped_outputs.py lpmtool/data/models scene01,scene02,scene03,scene08 \
        tests/fixtures/shipped_model_outputs.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from lpmtool.corpus import load_corpus
from lpmtool.models.lpm import LanguagePerceptionModel
from lpmtool.models.sg import SymbolGroundingModel
from lpmtool.perception import Pipeline
from lpmtool.perception.label import LabelClassifier
from lpmtool.world import get_observation


def main(folder: Path, scenes: list[str], out_path: Path) -> None:
    lpm = LanguagePerceptionModel.load(folder / "lpm.npz")
    sg = SymbolGroundingModel.load(folder / "sg.npz")
    pipeline = Pipeline(label_model=LabelClassifier.load(folder / "label_mlp.npz"))
    out: dict = {"lpm": {}, "sg": {}, "world_models": {}}
    world_models = {}
    for scene in scenes:
        world_models[scene] = wm = pipeline.perceive(get_observation(scene), "complete")
        out["world_models"][scene] = [{"id": o.id, "label": o.properties.get("label"),
                                       "label_scores": o.properties.get("label_scores")} for o in wm.objects]
    for ins in load_corpus().instructions:
        out["lpm"][ins.id] = lpm.infer(ins.phrases).nodes
        if ins.scene in world_models:
            out["sg"][ins.id] = sg.ground(ins.phrases, world_models[ins.scene]).nodes
    out_path.write_text(json.dumps(out, indent=0, sort_keys=True))


if __name__ == "__main__":
    main(Path(sys.argv[1]), sys.argv[2].split(","), Path(sys.argv[3]))
