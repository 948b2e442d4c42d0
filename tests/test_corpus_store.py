from __future__ import annotations

import json
import multiprocessing as mp
import os

import pytest

from lpmtool.corpus.store import AnnotatorLog, WriterLock, atomic_write_text
from lpmtool.errors import BadInput


def test_atomic_write_replaces_whole_file_and_leaves_no_temp(tmp_path):
    p = tmp_path / "sub" / "f.jsonl"
    atomic_write_text(p, "one\n")
    atomic_write_text(p, "two\n")
    assert p.read_text() == "two\n"
    assert sorted(os.listdir(p.parent)) == ["f.jsonl"]


def test_atomic_write_failure_keeps_old_content(tmp_path, monkeypatch):
    p = tmp_path / "f.txt"
    atomic_write_text(p, "old")

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        atomic_write_text(p, "new")
    assert p.read_text() == "old"
    assert os.listdir(tmp_path) == ["f.txt"]


def test_log_appends_and_latest_wins(tmp_path):
    with AnnotatorLog(tmp_path, "alice") as log:
        log.record("s-1", "perceptual", {"/": ["cd:blue"]}, reviewed=False)
        log.record("s-1", "task", {"/": []}, reviewed=True)
        log.record("s-1", "perceptual", {"/": ["cd:red"]}, reviewed=True)
    lines = (tmp_path / "annotators" / "alice.jsonl").read_text().splitlines()
    assert len(lines) == 3
    latest = AnnotatorLog(tmp_path, "alice").latest()
    assert latest[("s-1", "perceptual")].nodes == {"/": ["cd:red"]}
    assert latest[("s-1", "perceptual")].reviewed is True
    with AnnotatorLog(tmp_path, "alice") as log:
        assert log.compact() == 2
    assert len((tmp_path / "annotators" / "alice.jsonl").read_text().splitlines()) == 2
    assert AnnotatorLog(tmp_path, "alice").latest()[("s-1", "perceptual")].nodes == {"/": ["cd:red"]}


def test_record_rejects_bad_shape(tmp_path):
    with AnnotatorLog(tmp_path, "bob") as log, pytest.raises(BadInput, match="space"):
        log.record("s-1", "visual", {"/": []}, reviewed=False)


def test_bad_annotator_name(tmp_path):
    for bad in ("", "../x", "gold", "a b"):
        with pytest.raises(BadInput, match="annotator name"):
            AnnotatorLog(tmp_path, bad)


def test_second_writer_in_same_process_is_refused(tmp_path):
    a = AnnotatorLog(tmp_path, "carol").acquire()
    try:
        with pytest.raises(BadInput, match=rf"annotator file .*carol.jsonl is open in another lpmtool annotate \(pid {os.getpid()}\)"):
            AnnotatorLog(tmp_path, "carol").acquire()
    finally:
        a.release()
    AnnotatorLog(tmp_path, "carol").acquire().release()  # free again after release


def _hold(path, ready, stop):
    lock = WriterLock(path, "annotator file x")
    lock.acquire()
    ready.set()
    stop.wait(10)
    lock.release()


def test_second_writer_in_other_process_is_refused_and_lock_dies_with_it(tmp_path):
    ctx = mp.get_context("fork")
    ready, stop = ctx.Event(), ctx.Event()
    proc = ctx.Process(target=_hold, args=(tmp_path / "x.lock", ready, stop))
    proc.start()
    try:
        assert ready.wait(10)
        with pytest.raises(BadInput, match=rf"pid {proc.pid}"):
            WriterLock(tmp_path / "x.lock", "annotator file x").acquire()
    finally:
        stop.set()
        proc.join(10)
    WriterLock(tmp_path / "x.lock", "x").acquire()


def test_torn_tail_is_reported_by_readers_and_dropped_by_the_writer(tmp_path):
    with AnnotatorLog(tmp_path, "dave") as log:
        log.record("s-1", "perceptual", {"/": ["cd:blue"]}, reviewed=True)
    path = tmp_path / "annotators" / "dave.jsonl"
    with open(path, "a") as fh:
        fh.write('{"instruction": "s-1", "space": "perc')
    with pytest.raises(BadInput, match=r"dave.jsonl:2: truncated line"):
        AnnotatorLog(tmp_path, "dave").latest()
    with AnnotatorLog(tmp_path, "dave") as log:
        assert log.repaired and "truncated" in log.repaired
        assert list(log.latest()) == [("s-1", "perceptual")]
        log.record("s-1", "task", {"/": []}, reviewed=False)
    recs = [json.loads(x) for x in path.read_text().splitlines()]
    assert [r["space"] for r in recs] == ["perceptual", "task"]
