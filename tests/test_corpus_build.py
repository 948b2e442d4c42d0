"""`build_corpus` end to end on a hand-built scene (the world's functions replaced: no rendering)."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest
from corpus_fixtures import FIXTURE

from lpmtool import world
from lpmtool.corpus import AnnotatorLog, load_corpus
from lpmtool.corpus import generate as generate_module
from lpmtool.corpus.build import build_corpus
from lpmtool.errors import BadInput


@pytest.fixture
def fake_world(tmp_path, monkeypatch):
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    (scenes / "fx01.json").write_text(json.dumps({"id": "fx01", "objects": [{"id": o.id} for o in FIXTURE]}))
    monkeypatch.setenv("LPMTOOL_SCENES", str(scenes))
    spec = SimpleNamespace(id="fx01", table_size=(0.7, 1.0))
    monkeypatch.setattr(world, "list_scenes", lambda: ["fx01"])
    monkeypatch.setattr(world, "load_spec", lambda s: spec)
    monkeypatch.setattr(world, "get_ground_truth", lambda s: SimpleNamespace(objects=FIXTURE))
    monkeypatch.setattr(generate_module, "CANDIDATES_PER_SCENE", 30)
    return tmp_path


def test_build_writes_a_valid_corpus_and_refuses_to_orphan_annotator_files(fake_world):
    out = fake_world / "corpus"
    c = build_corpus(out, seed=1, per_scene=4)
    assert [i.id for i in c] == ["fx01-01", "fx01-02", "fx01-03", "fx01-04"]
    assert (out / "schema" / "gold.schema.json").exists()
    first = c.instructions[0]
    with AnnotatorLog(out, "ann") as log:
        log.record(first.id, "perceptual", first.perceptual, reviewed=True)
    again = build_corpus(out, seed=1, per_scene=4)           # the same corpus: the annotator file still fits
    assert [i.text for i in again] == [i.text for i in c]
    assert load_corpus(out).instructions[0].reviewed_by["perceptual"] == ["ann"]
    with pytest.raises(BadInput, match="annotator files"):
        build_corpus(out, seed=2, per_scene=4)
    assert [i.text for i in load_corpus(out, annotators=[])] == [i.text for i in c]   # untouched
    build_corpus(out, seed=2, per_scene=4, force=True)
