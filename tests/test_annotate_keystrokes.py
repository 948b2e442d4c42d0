"""Keystrokes to annotate one instruction from scratch (issue 14's target: scene01-02 in <= 60, from 251; issue 30
asks that the panes, Tab order and per-symbol review keep it <= 40).

scene01-02, "pick up the green cup that is near the bleach cleanser": 11 phrase nodes, 25 symbol placements in the
gold of the 160-symbol Γ^P (12 in Γ^P, 13 in Γ^S; 28 in the issue's, earlier, 124-symbol gold). The annotator starts from the shipped pre-annotation, clears it with one key and rebuilds
both spaces without the rule-based suggestion (which *is* the gold here):

- Γ^P: the trained language–perception model's suggestion, the model trained on the corpus *without* any scene01
  instruction (held out: it never saw this instruction or its scene), accepted for the whole instruction;
- Γ^S by hand, with the object table (objects and pick constraints chosen by their number), one exact-match
  filter for ``relation:near``, and "copy up" for the parents that hold what their child phrases hold.

Every key pressed through the Pilot is counted.
"""

from __future__ import annotations

import shutil

import pytest

from lpmtool.annotate import create_app
from lpmtool.annotate_core.scene import SceneObject, StaticScenes
from lpmtool.annotate_core.session import GoldSuggester
from lpmtool.annotate_core.suggest import ModelSuggester
from lpmtool.paths import corpus_dir

TARGET = 40
IID = "scene01-02"


@pytest.fixture(scope="module")
def held_out_lpm():
    from lpmtool.corpus import load_corpus
    from lpmtool.models.lpm import LanguagePerceptionModel

    corpus = load_corpus(corpus_dir(), annotators=[])
    train = [i for i in corpus.instructions if i.scene != "scene01"]
    assert train and all(i.scene != "scene01" for i in train)
    return LanguagePerceptionModel().fit(train)


def _scene01_table() -> StaticScenes:
    from lpmtool import world

    spec = world.load_spec("scene01")  # the objects as the table lists them (no render needed for the count)
    return StaticScenes({"scene01": [SceneObject(o.id, o.kind, o.color, "", "", (o.x, o.y, 0.0))
                                     for o in spec.objects]})


class Counter:
    def __init__(self, pilot):
        self.pilot = pilot
        self.keys = 0

    async def press(self, *keys: str) -> None:
        self.keys += len(keys)
        await self.pilot.press(*keys)


@pytest.mark.asyncio
async def test_scene01_02_from_scratch_to_gold_in_at_most_40_keystrokes(tmp_path, held_out_lpm):
    corpus = tmp_path / "corpus"
    shutil.copytree(corpus_dir(), corpus, ignore=shutil.ignore_patterns("annotators"))
    app = create_app(corpus, "alice", scenes=_scene01_table(),
                     suggesters=[GoldSuggester(), ModelSuggester(held_out_lpm)])
    async with app.run_test(size=(160, 48)) as pilot:
        await app.workers.wait_for_complete()
        await pilot.pause()
        keys = Counter(pilot)
        await keys.press("n")  # scene01-01 -> scene01-02
        assert app.iid == IID
        await keys.press("X")  # from scratch: every node of both spaces cleared
        s = app.session
        assert all(not s.symbols(IID, sp, a) for sp in ("perceptual", "task") for a in s.addresses(IID))
        # Γ^P: the held-out model's suggestion for the whole instruction
        await keys.press("s", "A")
        # Γ^S: objects and constraints from the table, by number
        await keys.press("t", "o")
        await keys.press("4", "p")            # /            constraint:pick(o4)
        await keys.press("j", "p")            # /0           constraint:pick(o4)
        await keys.press("j", "j", "space")   # /0/2         object:o4
        await keys.press("j", "space")        # /0/2/0       object:o4
        await keys.press(*["j"] * 6, "5", "space")  # /0/2/1/1/0/1/1  object:o5
        await keys.press("k", "space")        # /0/2/1/1/0/1 (PP) object:o5 ...
        await keys.press("slash", *"near", "enter")  # ... and relation:near (the exact match comes first)
        await keys.press("ctrl+up", "ctrl+b")  # VP copies the PP
        await keys.press("ctrl+up", "ctrl+b")  # S copies the VP
        await keys.press("ctrl+up", "ctrl+up", "ctrl+b")  # (WHNP stays empty) SBAR copies WHNP + S
        gold = {sp: getattr(s.instruction(IID), sp) for sp in ("perceptual", "task")}
        for sp in ("perceptual", "task"):
            got = {a: set(s.symbols(IID, sp, a)) for a in s.addresses(IID)}
            assert got == {a: set(gold[sp].get(a, ())) for a in s.addresses(IID)}, sp
        assert s.status.saved and not s.pending
        placements = sum(len(v) for sp in gold.values() for v in sp.values())
        assert len(s.addresses(IID)) == 11
        print(f"\nscene01-02 from scratch to gold ({placements} symbol placements): {keys.keys} keystrokes "
              f"(target <= {TARGET}; was 251)")
        assert keys.keys <= TARGET
        await pilot.press("escape", "q")  # (the filter box has the focus: q would be typed there)
    assert app.return_code == 0
