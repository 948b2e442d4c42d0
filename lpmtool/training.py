"""Training orchestration: the SG model's training data and `train_models` (what `lpmtool train` runs).

It lives beside `lpmtool.grounder` (which uses the trained models), not in `lpmtool.models`: the models define
what is learned and how it is inferred; this module decides on what data, renders and perceives scenes for it,
and writes the files.

The SG model learns groundings in world models that perception produced, so its features see what perception
really reports (misdetected colours, missing objects, box noise), not the simulator's truth. The corpus's Γ^S
annotations use the scene's TRUE object ids; `match_objects` (pixel overlap, training time only) maps them to
world-model ids, and a symbol whose object perception did not find is dropped from that example.

Which world models (`sg_world`): COMPLETE perception of each training scene is the base: the richest view of
the scene, every property present, so word × property weights are learned cleanly, and one perception per
scene serves all its instructions. The default, ``"both"``, adds per instruction the ADAPTIVE world model that
perception builds under the gold root Γ^P configuration: the model then also sees objects whose properties an
adaptive configuration did not compute, and the smaller object sets it meets at run time. Trained on complete
world models alone it grounds Υ* badly (a sugar packet without a geometry is then an unfamiliar object);
measured in docs/MODELS.md.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from lpmtool.language import Phrase
from lpmtool.models.lpm import LanguagePerceptionModel
from lpmtool.models.sg import SymbolGroundingModel
from lpmtool.shipped import LPM_FILE, SG_FILE  # noqa: F401 - the file names, re-exported (`training.LPM_FILE`)
from lpmtool.symbols import parse_task_symbol
from lpmtool.world_model import WorldModel


def to_world_ids(nodes: dict[str, list[str]], true_to_world: dict[str, str]) -> dict[str, list[str]]:
    """Rewrite task symbols from true object ids to world-model ids; symbols about unfound objects are dropped."""
    out: dict[str, list[str]] = {}
    for address, names in nodes.items():
        kept = []
        for name in names:
            sym = parse_task_symbol(name)
            if not sym.objects:
                kept.append(name)
            elif all(o in true_to_world for o in sym.objects):
                if sym.kind == "object":
                    kept.append(f"object:{true_to_world[sym.value]}")
                elif sym.value == "pick":
                    kept.append(f"constraint:pick({true_to_world[sym.args[0]]})")
                else:
                    a, r, b = sym.args
                    kept.append(f"constraint:place({true_to_world[a]},{r},{true_to_world[b]})")
        out[address] = kept
    return out


def world_to_true(world_model: WorldModel, scene: Any) -> dict[str, str]:
    """Candidate id -> true object id for a world model of a scene (id or spec path; training and evaluation
    only)."""
    from lpmtool.evaluation.matching import match_objects
    from lpmtool.world import get_ground_truth

    return match_objects(world_model, get_ground_truth(scene))


def _lean(world_model: WorldModel) -> WorldModel:
    """The world model without perception's per-object pixels and points (matched already; the SG reads only
    properties): a thousand training world models would otherwise hold gigabytes of them."""
    for o in world_model.objects:
        o.pixels = o.points = None
    return world_model


def sg_examples(instructions: Sequence[Any], *, sg_world: str = "complete", pipeline: Any = None,
                progress: Any = None, advance: Any = None) -> list[tuple[Phrase, WorldModel, dict[str, list[str]]]]:
    """(phrases, world model, task nodes in world-model ids) for each instruction (and world model);
    `advance(1)` is called after each instruction (a progress task's count). The default pipeline remembers
    its last observation (`Pipeline(remember=True)`): the instructions of a scene, which come together, share its
    segmentation and the elements computed on each candidate, and get the world models they would get one by
    one (tests/test_training.py); on the CI's 240 training instructions 11.6 s of CPU instead of 37.3 s."""
    if sg_world not in ("complete", "adaptive", "both"):
        raise ValueError(f"sg_world must be complete, adaptive or both, not {sg_world!r}")
    from lpmtool.perception import Pipeline
    from lpmtool.world import get_observation

    pipeline = pipeline or Pipeline(remember=True)
    complete: dict[str, tuple[WorldModel, dict[str, str]]] = {}
    out = []
    for ins in instructions:
        obs = None
        scene = getattr(ins, "spec", None) or ins.scene  # generated corpora carry their scene's spec path
        if sg_world in ("complete", "both"):
            if scene not in complete:
                obs = get_observation(scene)
                wm = pipeline.perceive(obs, "complete")
                mapping = world_to_true(wm, scene)  # (needs the pixels: before `_lean`)
                complete[scene] = (_lean(wm), mapping)
            wm, mapping = complete[scene]
            out.append((ins.phrases, wm, to_world_ids(ins.task, {t: c for c, t in mapping.items()})))
        if sg_world in ("adaptive", "both"):
            obs = obs or get_observation(scene)
            wm = pipeline.perceive(obs, ins.root_perceptual)
            mapping = world_to_true(wm, scene)
            out.append((ins.phrases, _lean(wm), to_world_ids(ins.task, {t: c for c, t in mapping.items()})))
        if progress is not None and len(out) % 200 < (2 if sg_world == "both" else 1):
            progress(f"SG training world models: {len(out)} ({ins.id})")
        if advance is not None:
            advance(1)
    return out


#: Generated scenes whose gold instructions the production models add to the shipped corpus (~13 each: 10 from
#: the generator with the extended templates, 2-3 reference cases; `lpmtool.corpus.generated`).
GENERATED_SCENES = 100
#: Negative rows kept per phrase when the SG trains on the production set (importance-weighted; `DCG`): the
#: thousand instructions' world models would otherwise need ~15 GB.
SG_NEGATIVE_BUDGET = 50


def production_instructions(corpus: Any = None, *, generated_scenes: int = GENERATED_SCENES,
                            exclude_types: tuple[str, ...] = (), progress: Any = None, advance: Any = None
                            ) -> list[Any]:
    """The shipped corpus plus the generated training corpus (instructions of `exclude_types` left out);
    `advance(1)` after each generated scene."""
    from lpmtool.corpus import load_corpus
    from lpmtool.corpus.generated import generated_corpus

    corpus = corpus or load_corpus()
    ins = list(corpus.instructions)
    if generated_scenes:
        gen = generated_corpus("train", n_scenes=generated_scenes, progress=progress, advance=advance).instructions
        ins += [g for g in gen if not set(g.types) & set(exclude_types)]
    return ins


def train_models(models_dir: Path, *, corpus: Any = None, sg_world: str = "both", beam_width: int = 4,
                 C: float | None = None, random_state: int = 0, generated_scenes: int = GENERATED_SCENES,
                 exclude_types: tuple[str, ...] = (), progress: Any = None) -> dict[str, Any]:
    """Train the LPM and the SG model and save them in `models_dir`; returns a summary.

    The production models learn from the shipped corpus plus `generated_scenes` scenes of the generated gold
    corpus (built once and cached; 0 = the shipped corpus alone, what the paper-protocol experiments use).
    `C` overrides both models' regularisation; by default each keeps its own (they differ: the LPM's is tuned
    for small training sets, see docs/MODELS.md).
    """
    if corpus is not None and not generated_scenes:
        ins = list(corpus.instructions)
    else:
        ins = production_instructions(corpus, generated_scenes=generated_scenes, exclude_types=exclude_types,
                                      progress=progress)
    reg = {} if C is None else {"C": C}
    lpm = LanguagePerceptionModel(beam_width=beam_width, random_state=random_state, **reg).fit(ins)
    lpm_path = lpm.save(Path(models_dir) / LPM_FILE)
    t0 = time.perf_counter()
    examples = sg_examples(ins, sg_world=sg_world, progress=progress)
    perceive_s = time.perf_counter() - t0
    budget = SG_NEGATIVE_BUDGET if len(ins) > 200 else None
    sg = SymbolGroundingModel(beam_width=beam_width, random_state=random_state, negative_budget=budget,
                              sg_world=sg_world, **reg).fit(examples)
    sg_path = sg.save(Path(models_dir) / SG_FILE)
    return {
        "instructions": len(ins),
        "lpm": {"path": str(lpm_path), "training_s": lpm.training_time_s_,
                "examples": lpm.dcg_.factor_.n_examples_, "features": lpm.dcg_.factor_.n_features_},
        "sg": {"path": str(sg_path), "training_s": sg.training_time_s_, "perception_s": perceive_s,
               "world_models": sg_world, "examples": sg.dcg_.factor_.n_examples_,
               "features": sg.dcg_.factor_.n_features_, "unmapped_symbols": sg.dcg_.unknown_symbols_},
    }
