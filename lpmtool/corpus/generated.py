"""Generated gold corpora: the production models' extra training data, and the generalization benchmark.

The shipped corpus is the paper's 100 instructions; models trained on it learn its phrasing (every relative
clause says "near"), not what the words mean. `generated_corpus` runs the corpus generator
(`lpmtool.corpus.generate`, with the extended templates: regions and superlative landmarks inside relative
clauses, a relative clause in the first of two commands, plurals with regions, bare "box") and the gold
annotator over freshly generated scenes, and adds *reference cases*: instructions whose singular definite
matches nothing ("pick up the gear" with no gear on the table) or several objects ("pick up the cup" with two
cups), gold-annotated with what each phrase matches and no constraint, so that the SG model learns that "the
X" grounds to the X's there are, not to the nearest fit.

Two corpora, on disjoint scene seeds (and disjoint from the corpus scenes and the label network's training
scenes): ``train`` (what `lpmtool train` adds to the shipped corpus) and ``bench`` (the generalization
benchmark's test instructions, on scenes no model trained on); and ``piles``, the same test instructions on the
clutter benchmark piles (`lpmtool.world.clutter_sets.BENCH_SEEDS`, objects lying, leaning and touching). Both are deterministic for their seed and
cached under ``.cache/generated/`` (the scenes' specs beside them), keyed by `VERSION`.

`construction_types` names the constructions of an instruction from its parse alone; the benchmark holds whole
types out of the training data (`HELD_OUT`).

The extended grammar's constructions (docs/LANGUAGE.md) come in as *extension cases*, made afresh from each
scene's ground truth like the reference cases (so the cached grounded instructions stay as they were): in both
corpora, plurals of the new nouns ("pick up all the gears", "pick up the red blocks") and bare head nouns ("pick
up the bottle" where one bottle stands, "put the red cube near the can"); in the ``bench`` corpus also *surface
variants* of its grounded instructions, said as a person types them (synonyms: "grab", "next to", "onto"; a
pronoun: "... and put it near ..."; a missing determiner: "pick up red cube"), whose canonical tree
(`lpmtool.language.canonical`) is the original's, so they keep its gold. Instructions are parsed with the
``extended`` grammar (a paper sentence gets its paper tree). The ``bench`` corpus also has *selection cases*
(`_selection_cases`): ordinals, relational superlatives and "them" for an earlier plural, gold-annotated from the
scene's ground truth by the annotator (``corpus/GUIDE.md``), with the generator's margins.
"""

from __future__ import annotations

import json
import random
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lpmtool.corpus.generated_cases import (  # noqa: F401 - re-exported: the corpus's record and its cases
    HELD_OUT,
    MODIFIED_REFERENCE_CASES,
    GeneratedInstruction,
    _extension_cases,
    _modified_reference_cases,
    _reference_cases,
    _selection_cases,
    _surface_variants,
    construction_types,
    lenient_task_nodes,
    primary_type,
    surface_types,
)
from lpmtool.language import parse_phrases

#: Bump when the guide, the generator or the reference cases change: cached corpora are rebuilt.
VERSION = 2
#: Scene-seed bases (the corpus scenes are hand-seeded; the label network trains on 100_000 + ...).
SEEDS = {"train": 3, "bench": 5, "piles": 7}
OBJECTS_RANGE = (10, 20)
#: Extension cases per scene and purpose (module docstring).
EXTENSION_CASES = {"train": {"plural": 2, "bare": 1}, "bench": {"plural": 2, "bare": 2},
                   "piles": {"plural": 0, "bare": 0}}  # (piles: none, their corpus stays as it was)
#: Surface variants per bench scene (of its grounded instructions).
SURFACE_VARIANTS = 3
#: Selection cases per scene and purpose (`_selection_cases`: ordinals, relational superlatives, "them"); bench
#: only: the models read their canonical words, and the reference semantics make the choice.
SELECTION_CASES = {"train": {"ordinal": 0, "relational": 0, "robot": 0, "them": 0},
                   "bench": {"ordinal": 2, "relational": 2, "robot": 1, "them": 1},
                   "piles": {"ordinal": 0, "relational": 0, "robot": 0, "them": 0}}
#: Reference cases per scene and purpose (pick-up ones; a place with such a landmark may come on top).
#: (More ambiguous ones in training: the SG must learn that "the X" grounds to every X there is, against a
#: thousand instructions where the X is one object.)
REFERENCE_CASES = {"train": {"nothing": 1, "ambiguous": 2}, "bench": {"nothing": 3, "ambiguous": 3},
                   "piles": {"nothing": 3, "ambiguous": 3}}


@dataclass
class GeneratedCorpus:
    purpose: str
    instructions: list[GeneratedInstruction]
    root: Path
    build_s: float = 0.0

    def scene_spec(self, scene: str) -> Path:
        return self.root / "scenes" / f"{scene}.json"


def corpus_root(purpose: str) -> Path:
    from lpmtool.paths import cache_dir

    return cache_dir() / "generated" / f"{purpose}-v{VERSION}"


def generated_corpus(purpose: str = "train", *, n_scenes: int = 100, per_scene: int = 10,
                     progress: Callable[[str], None] | None = None,
                     advance: Callable[[int], None] | None = None) -> GeneratedCorpus:
    """The generated corpus for `purpose` (``train`` or ``bench``) over its first `n_scenes` scenes.

    Scenes are drawn in a fixed order (an arrangement where the generator cannot find `per_scene`
    unambiguous instructions is skipped); each scene's instructions are cached on their own, so a larger
    `n_scenes` reuses what a smaller one built. Grounded texts are unique across the corpus (the first scene
    keeps one); a reference case ("pick up the cup" where there are two) may recur in other scenes.
    `advance(1)` is called after each scene (a progress task's count).
    """
    if purpose not in SEEDS:
        raise ValueError(f"purpose must be one of {', '.join(SEEDS)}, not {purpose!r}")
    root = corpus_root(purpose)
    started = time.perf_counter()
    out: list[GeneratedInstruction] = []
    seen: set[str] = set()
    made = attempt = 0
    while made < n_scenes:
        attempt += 1
        if purpose == "piles" and attempt > len(_pile_ids()):
            break  # the benchmark piles are a fixed set: fewer scenes than asked when some give no corpus
        scene = _scene(purpose, root, attempt, per_scene)
        if scene is None:
            continue
        made += 1
        for ins in scene:
            key = ins.text if ins.status == "grounded" else (ins.scene, ins.text)  # a reference case per scene
            if key not in seen:
                seen.add(key)
                out.append(ins)
        if progress is not None and made % 10 == 0:
            progress(f"generated {purpose} corpus: {made}/{n_scenes} scenes, {len(out)} instructions")
        if advance is not None:
            advance(1)
    return GeneratedCorpus(purpose, out, root, time.perf_counter() - started)


class _DamagedIndex(Exception):
    """A cached scene index that fails its check."""


def _header(purpose: str, attempt: int, per_scene: int, records: int) -> dict[str, Any]:
    return {"cache": "lpmtool-generated", "version": VERSION, "purpose": purpose, "attempt": attempt,
            "per_scene": per_scene, "records": records}


def _read_index(index: Path, root: Path, purpose: str, attempt: int, per_scene: int) -> list[GeneratedInstruction]:
    """The grounded instructions of a cached scene index, checked: its first line records what made it and how
    many records follow (a truncated file is caught), every record parses, and the scene's spec beside it loads.
    A file written before the header existed is accepted when it is not empty and every line parses (an empty one
    is rebuilt: it cannot tell a skipped draw from a truncated file)."""
    from lpmtool.world import load_spec

    try:
        lines = index.read_text(encoding="utf-8").splitlines()
        rows = [json.loads(line) for line in lines]
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise _DamagedIndex(f"{type(exc).__name__}: {str(exc)[:60]}") from None
    if rows and isinstance(rows[0], dict) and "cache" in rows[0]:
        head, rows = rows[0], rows[1:]
        if head != _header(purpose, attempt, per_scene, len(rows)):
            raise _DamagedIndex(f"its header {json.dumps(head)[:80]} does not match {len(rows)} records of "
                                f"{purpose} draw {attempt}")
    elif not rows:
        raise _DamagedIndex("an empty file")
    out = []
    try:
        for r in rows:
            if r["status"] != "grounded":
                continue  # reference cases are made afresh (`_scene_references`: cheap, their counts may change)
            out.append(GeneratedInstruction(r["id"], r["scene"], root / "scenes" / f"{r['scene']}.json",
                                            r["text"], r["perceptual"], r["task"], r["status"], r["template"],
                                            tuple(r["types"])))
    except (KeyError, TypeError) as exc:
        raise _DamagedIndex(f"a record without {exc}") from None
    if out:
        try:
            load_spec(out[0].spec)
        except Exception as exc:  # noqa: BLE001 - a damaged spec beside the index: the draw is built again
            raise _DamagedIndex(f"its scene spec: {str(exc)[:80]}") from None
    return out


def _scene(purpose: str, root: Path, attempt: int, per_scene: int) -> list[GeneratedInstruction] | None:
    """The instructions of one scene draw (None: the draw was skipped), from the cache or built. A cached index
    that fails its check (`_read_index`) is built again once, with a one-line note; a folder in its place is a
    one-line `BadInput`."""
    from lpmtool.atomic import atomic_write_text
    from lpmtool.errors import BadInput

    index = root / f"k{per_scene}" / f"{purpose}{attempt:04d}.jsonl"
    if index.is_dir():
        raise BadInput(f"{index}: a folder where a cached generated scene belongs; remove it")
    if index.exists():
        try:
            out = _read_index(index, root, purpose, attempt, per_scene)
            return out + _scene_references(purpose, attempt, out) if out else None
        except _DamagedIndex as exc:
            print(f"lpmtool: note: {index}: a damaged cached generated scene ({exc}); building it again",
                  file=sys.stderr)
    built = _build_scene(purpose, root, attempt, per_scene) or []
    head = _header(purpose, attempt, per_scene, len(built))
    atomic_write_text(index, "".join(json.dumps(r) + "\n" for r in [head, *(i.to_json() for i in built)]))
    out = _read_index(index, root, purpose, attempt, per_scene)
    return out + _scene_references(purpose, attempt, out) if out else None


def _scene_references(purpose: str, attempt: int, grounded: list[GeneratedInstruction]
                      ) -> list[GeneratedInstruction]:
    """The reference cases of one scene draw (from its cached render's ground truth; seeded by the draw)."""
    from lpmtool import world

    if not grounded:
        return []
    spec_path = grounded[0].spec
    truth = world.get_ground_truth(spec_path)
    rng = random.Random(SEEDS[purpose] * 7_000_003 + attempt)
    seen = {i.text for i in grounded}
    scene = grounded[0].scene
    cases = _reference_cases(truth.objects, rng, seen, REFERENCE_CASES[purpose])
    seen |= {c[0] for c in cases}
    modified = _modified_reference_cases(truth.objects, random.Random(SEEDS[purpose] * 9_000_011 + attempt), seen,
                                         MODIFIED_REFERENCE_CASES[purpose])
    out = [GeneratedInstruction(f"{scene}-r{k + 1}", scene, spec_path, text, perceptual, task, status,
                                f"reference_{status}", construction_types(parse_phrases(text)))
           for k, (text, status, perceptual, task) in enumerate(cases)]
    out += [GeneratedInstruction(f"{scene}-m{k + 1}", scene, spec_path, text, perceptual, task, status,
                                 f"reference_modified_{status}", construction_types(parse_phrases(text)))
            for k, (text, status, perceptual, task) in enumerate(modified)]
    seen |= {c[0] for c in modified}
    extension = _extension_cases(truth.objects, random.Random(SEEDS[purpose] * 11_000_027 + attempt), seen,
                                 EXTENSION_CASES[purpose])
    out += [GeneratedInstruction(f"{scene}-x{k + 1}", scene, spec_path, text, perceptual, task, status,
                                 "extended", construction_types(parse_phrases(text, "extended")))
            for k, (text, status, perceptual, task) in enumerate(extension)]
    if purpose == "bench":
        out += _surface_variants(grounded, random.Random(SEEDS[purpose] * 13_000_027 + attempt), SURFACE_VARIANTS)
    seen |= {i.text for i in out}
    selection = _selection_cases(truth.objects, random.Random(SEEDS[purpose] * 17_000_023 + attempt), seen,
                                 SELECTION_CASES[purpose])
    out += [GeneratedInstruction(f"{scene}-o{k + 1}", scene, spec_path, text, perceptual, task, status, "selection",
                                 tuple(sorted(set(construction_types(parse_phrases(text, "extended")))
                                              | set(surface_types(text)))))
            for k, (text, status, perceptual, task) in enumerate(selection)]
    return out


def _pile_ids() -> list[str]:
    from lpmtool.world.clutter_sets import bench_ids

    return bench_ids()


def _build_scene(purpose: str, root: Path, attempt: int, per_scene: int) -> list[GeneratedInstruction] | None:
    from lpmtool import world
    from lpmtool.corpus.generate import build
    from lpmtool.errors import WorkFailed

    seed = SEEDS[purpose]
    rng = random.Random(seed * 1_000_003 + attempt)
    n_obj = rng.randint(*OBJECTS_RANGE)
    if purpose == "piles":  # the clutter benchmark piles, in seed order (never trained on)
        spec = world.load_spec(_pile_ids()[attempt - 1])
    else:
        spec = world.generate_spec(n_obj, seed=seed * 100_000 + attempt, scene_id=f"{purpose}{attempt:04d}")
    truth = world.get_ground_truth(spec)
    try:
        built = build([(spec.id, truth.objects, float(spec.table_size[1]))], per_scene, seed * 7 + attempt,
                      extended=True)
    except WorkFailed:
        return None  # too few unambiguous instructions in this arrangement
    path = world.write_spec(spec, root / "scenes")
    gold = {(g.instruction, g.space): g.nodes for g in built.gold}
    out = [GeneratedInstruction(rec.id, spec.id, path, rec.text, gold[(rec.id, "perceptual")],
                                gold[(rec.id, "task")], "grounded", rec.template or "",
                                construction_types(parse_phrases(rec.text))) for rec in built.instructions]
    return out  # (the reference cases are added on load: `_scene_references`)
