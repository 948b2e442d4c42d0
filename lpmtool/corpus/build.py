"""``lpmtool corpus build``: scenes in, a validated corpus directory out.

The committed corpus uses the committed scenes (scene01..scene10) and their cached ground truth. A scaling
corpus (``--scenes N``) generates N new scene specs with `lpmtool.world.generate_spec` (seeded from the corpus
seed), writes them to ``<out>/scenes/`` so the corpus is self-contained (the loader resolves object ids there
first), renders each once for its ground truth, and generates the instructions with the same guarantees.
The result is written atomically and re-loaded with full validation before the command succeeds.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from lpmtool.corpus.corpus import GOLD_FILE, INSTRUCTIONS_FILE, Corpus, load_corpus, write_corpus
from lpmtool.corpus.generate import build
from lpmtool.corpus.store import list_annotators
from lpmtool.errors import BadInput
from lpmtool.paths import corpus_dir


def build_corpus(out: str | Path | None = None, *, seed: int = 0, n_scenes: int | None = None,
                 per_scene: int = 10, n_objects: int = 15, force: bool = False,
                 progress: Callable[[str], None] | None = None) -> Corpus:
    """Build and write a corpus; returns it loaded back (validated, gold only)."""
    from lpmtool import world

    root = Path(out) if out is not None else corpus_dir()
    existing = (root / INSTRUCTIONS_FILE).exists() or (root / GOLD_FILE).exists()
    if n_scenes is None:
        ids = world.list_scenes()
        if not ids:
            raise BadInput("no scenes in the scenes directory: run lpmtool scenes generate first")
        specs = [world.load_spec(s) for s in ids]
    else:
        specs = []
        for i in range(n_scenes):
            spec = world.generate_spec(n_objects, seed=seed * 100_000 + i, scene_id=f"gen{i + 1:04d}")
            specs.append(spec)
            if progress is not None and (i + 1) % 10 == 0:
                progress(f"generated {i + 1}/{n_scenes} scenes")
    scenes = []
    for spec in specs:
        truth = world.get_ground_truth(spec)
        scenes.append((spec.id, truth.objects, float(spec.table_size[1])))
    # scaling corpora: fewer candidates per scene (coverage is reached across many scenes anyway)
    limit = None if n_scenes is None else max(40, 4 * per_scene)
    built = build(scenes, per_scene, seed, progress=progress, candidates_per_scene=limit)
    if existing and not force:
        old = (root / INSTRUCTIONS_FILE).read_text(encoding="utf-8") if (root / INSTRUCTIONS_FILE).exists() else ""
        from lpmtool.corpus.store import jsonl_text

        if old != jsonl_text([r.to_json() for r in built.instructions]) and list_annotators(root):
            raise BadInput(f"{root} holds a different corpus with annotator files ({', '.join(list_annotators(root))})"
                           ": their corrections would refer to other instructions; use --force or another --out")
    if n_scenes is not None:
        for spec in specs:
            world.write_spec(spec, root / "scenes")
    write_corpus(root, built.instructions, built.gold)
    return load_corpus(root, annotators=[], reparse=True)


def reannotate_corpus(root: str | Path | None = None, *, space: str = "full") -> Corpus:
    """Annotate the committed instructions again with the gold annotator (their texts and trees kept) and write
    the gold file: what a guide change needs. Each instruction must still resolve to its constraints and its
    root Γ^P must be sufficient and minimal in its scene; the first that is not is a `BadInput` naming it."""
    import json

    from lpmtool import world
    from lpmtool.corpus.annotator import annotate
    from lpmtool.corpus.meaning import interpret
    from lpmtool.corpus.records import GoldRecord, InstructionRecord
    from lpmtool.corpus.resolve import Unresolved, views_of
    from lpmtool.corpus.sufficiency import redundant, sufficient
    from lpmtool.language import parse_phrases

    root = Path(root) if root is not None else corpus_dir()
    path = root / INSTRUCTIONS_FILE
    records = [InstructionRecord.from_json(json.loads(line), f"{path}:{i}")
               for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1) if line.strip()]
    gold = []
    for rec in records:
        phrases = parse_phrases(rec.text)
        views = views_of(world.get_ground_truth(rec.scene).objects, space)
        try:
            a = annotate(phrases, views, space)
        except Unresolved as exc:
            raise BadInput(f"{rec.id} ({rec.text!r}) no longer resolves in {rec.scene}: {exc}") from exc
        actions = interpret(phrases, space)["/"]
        ok, why = sufficient(actions, views, a.root_perceptual)  # type: ignore[arg-type]
        extra = redundant(actions, views, a.root_perceptual)  # type: ignore[arg-type]
        if not ok or extra:
            raise BadInput(f"{rec.id} ({rec.text!r}): root Γ^P {a.root_perceptual} is "
                           + (f"not sufficient ({why})" if not ok else f"not minimal ({extra})"))
        gold.append(GoldRecord(rec.id, "perceptual", a.perceptual))
        gold.append(GoldRecord(rec.id, "task", a.task))
    write_corpus(root, records, gold)
    return load_corpus(root, annotators=[], reparse=True)
