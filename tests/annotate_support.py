"""Shared fixtures of the annotation tests: a 6-instruction corpus over two small scenes (no rendering)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from lpmtool.annotate_core.scene import StaticScenes

FIXTURE = Path(__file__).parent / "fixtures" / "annotate_corpus"


def make_corpus(tmp_path: Path) -> Path:
    d = tmp_path / "corpus"
    shutil.copytree(FIXTURE, d)
    return d


def scenes(corpus: Path) -> StaticScenes:
    src = StaticScenes.from_json(corpus / "objects.json")
    rgb = np.zeros((30, 40, 3), np.uint8)
    rgb[:, :20] = (200, 30, 30)
    rgb[:, 20:] = (30, 30, 200)
    return StaticScenes(src._objects, {"fx01": rgb, "fx02": rgb})


def app_kwargs(corpus: Path) -> dict:
    s = scenes(corpus)
    return {"scenes": s, "scene_objects": s.scene_objects}


def read_log(corpus: Path, name: str) -> list[dict]:
    path = corpus / "annotators" / f"{name}.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def latest(corpus: Path, name: str) -> dict[tuple[str, str], dict]:
    return {(r["instruction"], r["space"]): r for r in read_log(corpus, name)}
