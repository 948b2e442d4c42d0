"""The committed corpus (corpus/*.jsonl): the paper's shape, valid, and reproducible from the annotator."""

from __future__ import annotations

import json

import pytest

from lpmtool.cli import main
from lpmtool.corpus import load_corpus
from lpmtool.corpus.stats import corpus_stats
from lpmtool.paths import project_root

CORPUS = project_root() / "corpus"


@pytest.fixture(scope="module")
def corpus():
    return load_corpus(CORPUS, annotators=[], reparse=True, schema=True)


def test_shape_of_the_paper(corpus):
    s = corpus_stats(corpus)
    assert s["instructions"] == 100 and s["unique_instructions"] == 100
    assert s["per_scene"] == {f"scene{i:02d}": 10 for i in range(1, 11)}
    assert s["root_count_range"] == [1, 7]
    assert all(s["root_count_histogram"][str(k)] > 0 for k in range(1, 8))
    assert s["rules_used"] == 23
    assert s["words_used"] >= 50


def test_cli_validate_and_stats(capsys):
    assert main(["corpus", "validate", str(CORPUS)]) == 0
    assert "ok: 100 instructions" in capsys.readouterr().out
    assert main(["corpus", "stats", str(CORPUS), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["instructions"] == 100 and out["unique_instructions"] == 100
    assert set(out["root_count_histogram"]) == {str(k) for k in range(1, 8)}


def test_cli_reports_a_broken_line(tmp_path, capsys):
    for name in ("instructions.jsonl", "gold.jsonl"):
        (tmp_path / name).write_text((CORPUS / name).read_text())
    lines = (tmp_path / "gold.jsonl").read_text().splitlines(keepends=True)
    rec = json.loads(lines[16])
    first = next(iter(rec["nodes"]))
    rec["nodes"][first] = ["cd:purple"] if rec["space"] == "perceptual" else ["object:o99"]
    lines[16] = json.dumps(rec) + "\n"
    (tmp_path / "gold.jsonl").write_text("".join(lines))
    assert main(["corpus", "validate", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "gold.jsonl:17: nodes[" in err and err.count("\n") == 1


@pytest.mark.slow
def test_gold_is_the_annotators_output_on_the_ground_truth(corpus):
    """Re-annotating every instruction in its rendered scene (cached render) reproduces gold exactly."""
    from lpmtool.corpus.annotator import annotate
    from lpmtool.world import get_ground_truth

    for scene, items in corpus.by_scene().items():
        objects = get_ground_truth(scene).objects
        for ins in items:
            a = annotate(ins.phrases, objects)
            assert a.perceptual == ins.perceptual, ins.id
            assert a.task == ins.task, ins.id
