"""The shipped models (`lpmtool.shipped`): first use copies them, the fingerprint notices a stale corpus or
feature code, shipping refuses stale models; and retraining is deterministic.

A full retrain of the production models takes minutes, too slow for the suite; instead a tiny configuration
(the LPM on 30 corpus instructions) is trained twice and must give identical weights and files (the SG
model's determinism is tested in test_models_sg)."""

from __future__ import annotations

import json
import shutil
import warnings

import numpy as np
import pytest

from lpmtool import model_files, paths, shipped
from lpmtool.errors import BadInput


@pytest.fixture
def corpus_copy(tmp_path, monkeypatch):
    folder = tmp_path / "corpus"
    folder.mkdir()
    for name in shipped.DATA_FILES:
        shutil.copyfile(paths.corpus_dir() / name, folder / name)
    monkeypatch.setenv("LPMTOOL_CORPUS", str(folder))
    return folder


@pytest.fixture
def fake_shipped(tmp_path, monkeypatch):
    folder = tmp_path / "shipped"
    folder.mkdir()
    for i, name in enumerate(shipped.MODEL_FILES):  # model files (of the right kind) that hold no model
        model_files.save(folder / name, shipped.KINDS[name], {"fake": i})
    monkeypatch.setattr(shipped, "SHIPPED_DIR", folder)
    shipped.write_fingerprint(folder)
    return folder


def test_the_fingerprint_is_stable_and_a_fresh_record_is_current(tmp_path, corpus_copy):
    assert shipped.fingerprint() == shipped.fingerprint()
    shipped.write_fingerprint(tmp_path)
    assert shipped.stale_reasons(tmp_path) == []
    assert shipped.staleness_note(tmp_path) is None


def test_a_changed_corpus_makes_the_models_stale(tmp_path, corpus_copy):
    shipped.write_fingerprint(tmp_path)
    gold = corpus_copy / "gold.jsonl"
    gold.write_text(gold.read_text().replace("pick up", "pick up", 1) + "\n")
    reasons = shipped.stale_reasons(tmp_path)
    assert reasons == ["the corpus (corpus/instructions.jsonl, gold.jsonl)"]
    note = shipped.staleness_note(tmp_path)
    assert "stale" in note and "lpmtool train" in note and "\n" not in note


def test_changed_constants_and_feature_code_are_named(tmp_path, corpus_copy):
    shipped.write_fingerprint(tmp_path)
    record = json.loads((tmp_path / shipped.FINGERPRINT_FILE).read_text())
    record["constants"]["training.py:GENERATED_SCENES"] = "7"
    record["feature_code"] = "0" * 64
    (tmp_path / shipped.FINGERPRINT_FILE).write_text(json.dumps(record))
    reasons = shipped.stale_reasons(tmp_path)
    assert any(r.startswith("the feature code (") for r in reasons)
    assert any(r.startswith("training.py:GENERATED_SCENES (7 -> ") for r in reasons)


def test_a_folder_without_a_fingerprint_is_not_judged(tmp_path):
    assert shipped.stale_reasons(tmp_path) is None and shipped.staleness_note(tmp_path) is None


def test_first_use_copies_the_shipped_models_once_and_says_so(tmp_path, fake_shipped):
    said = []
    target = tmp_path / "models"
    assert shipped.seed(target, log=said.append)
    assert len(said) == 1 and "first use" in said[0] and "lpmtool train" in said[0]
    for name in shipped.MODEL_FILES:
        assert (target / name).read_bytes() == (fake_shipped / name).read_bytes()
    assert json.loads((target / shipped.FINGERPRINT_FILE).read_text())["copied_from"] == "shipped"
    (target / "lpm.npz").write_bytes(b"retrained here")
    assert not shipped.seed(target, log=said.append)  # a folder with models of its own is left alone
    assert (target / "lpm.npz").read_bytes() == b"retrained here" and len(said) == 1


def test_models_dir_only_names_a_folder_and_the_first_use_copy_is_an_explicit_step(tmp_path, fake_shipped,
                                                                                   monkeypatch):
    monkeypatch.setenv("LPMTOOL_MODELS", str(tmp_path / "elsewhere"))
    assert paths.models_dir() == tmp_path / "elsewhere" and not (tmp_path / "elsewhere").exists()
    monkeypatch.delenv("LPMTOOL_MODELS")
    monkeypatch.setenv("LPMTOOL_ROOT", str(tmp_path))
    assert paths.models_dir() == tmp_path / "models" and not (tmp_path / "models").exists()
    said = []
    assert shipped.models_folder(None, log=said.append) == tmp_path / "models"
    assert (tmp_path / "models" / "sg.npz").exists() and len(said) == 1 and "first use" in said[0]


def test_ship_refuses_missing_or_stale_models(tmp_path, fake_shipped, corpus_copy):
    with pytest.raises(BadInput, match="run `lpmtool train` first"):
        shipped.ship(tmp_path / "empty")
    trained = tmp_path / "trained"
    shipped.seed(trained, log=lambda m: None)
    shipped.write_fingerprint(trained)
    assert "copied_from" not in json.loads((trained / shipped.FINGERPRINT_FILE).read_text())
    (corpus_copy / "gold.jsonl").write_text("changed\n")
    with pytest.raises(BadInput, match="stale"):
        shipped.ship(trained)


def test_the_shipped_models_are_current_with_the_corpus():
    """The models in lpmtool/data/models were trained on this corpus, grammar and training constants; a change
    of the feature code since is reported (retrain and `lpmtool train --ship`)."""
    if not shipped.shipped_available():
        pytest.skip("no models shipped in lpmtool/data/models")
    reasons = shipped.stale_reasons(shipped.SHIPPED_DIR)
    assert reasons is not None, "the shipped models have no fingerprint.json"
    code = [r for r in reasons if r.startswith("the feature code")]
    stale = [r for r in reasons if r not in code]
    assert stale == [], f"the shipped models are stale ({'; '.join(stale)}): run `lpmtool train --ship`"
    if code:
        warnings.warn(f"shipped models: {code[0]} changed since they were trained; retrain and ship them "
                      "(`lpmtool train --ship`)", stacklevel=1)
    record = json.loads((shipped.SHIPPED_DIR / shipped.FINGERPRINT_FILE).read_text())
    for name, digest in record["files"].items():
        assert shipped._sha256(shipped.SHIPPED_DIR / name) == digest, f"{name} is not the file fingerprinted"


@pytest.mark.slow
def test_retraining_a_tiny_configuration_is_deterministic(tmp_path):
    from lpmtool.corpus import load_corpus
    from lpmtool.models.lpm import LanguagePerceptionModel

    instructions = [i for i in load_corpus().instructions if i.scene in ("scene01", "scene02", "scene03")]
    one = LanguagePerceptionModel(random_state=0).fit(instructions)
    two = LanguagePerceptionModel(random_state=0).fit(instructions)
    assert np.array_equal(one.dcg_.factor_.coef_, two.dcg_.factor_.coef_)
    assert one.dcg_.factor_.intercept_ == two.dcg_.factor_.intercept_
    assert np.array_equal(one.dcg_.factor_.vocabulary_, two.dcg_.factor_.vocabulary_)
    for ins in instructions[:5]:
        assert one.predict(ins.phrases) == two.predict(ins.phrases)


def test_atomic_write_files_changes_nothing_unless_every_file_is_written(tmp_path, monkeypatch):
    import os

    from lpmtool import atomic

    (tmp_path / "a").write_bytes(b"old a")
    (tmp_path / "b").write_bytes(b"old b")
    real_fsync = os.fsync
    calls = []

    def full_disk_on_the_second(fd):
        calls.append(fd)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real_fsync(fd)

    monkeypatch.setattr(atomic.os, "fsync", full_disk_on_the_second)
    with pytest.raises(OSError, match="No space"):
        atomic.atomic_write_files({tmp_path / "a": b"new a", tmp_path / "b": b"new b"})
    assert (tmp_path / "a").read_bytes() == b"old a" and (tmp_path / "b").read_bytes() == b"old b"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b"]  # no temporary file left
    monkeypatch.setattr(atomic.os, "fsync", real_fsync)
    atomic.atomic_write_files({tmp_path / "a": b"new a", tmp_path / "b": b"new b"})
    assert (tmp_path / "a").read_bytes() == b"new a" and (tmp_path / "b").read_bytes() == b"new b"


def test_the_label_networks_pile_count_is_in_the_fingerprint(tmp_path, corpus_copy):
    """Issue 25: the label network learns from `DEFAULT_CLUTTER` training piles; models trained from another
    count are stale, and the shipped record names the count its network was trained on (60)."""
    from lpmtool.evaluation.label_training import DEFAULT_CLUTTER

    key = "evaluation/label_training.py:DEFAULT_CLUTTER"
    assert shipped.fingerprint()["constants"][key] == str(DEFAULT_CLUTTER)
    assert json.loads((shipped.SHIPPED_DIR / shipped.FINGERPRINT_FILE).read_text())["constants"][key] == "60"
    shipped.write_fingerprint(tmp_path)
    record = json.loads((tmp_path / shipped.FINGERPRINT_FILE).read_text())
    record["constants"][key] = "5"
    (tmp_path / shipped.FINGERPRINT_FILE).write_text(json.dumps(record))
    assert any(r.startswith(f"{key} (5 -> {DEFAULT_CLUTTER})") for r in shipped.stale_reasons(tmp_path))
