"""Process-level behaviour: kill -9 right after an edit keeps it; headless modules never load Textual; the
`lpmtool agree` command."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

from annotate_support import latest, make_corpus, scenes

from lpmtool.annotate_core import open_session
from lpmtool.cli import main

ROOT = Path(__file__).resolve().parents[1]

DRIVER = textwrap.dedent("""
    import asyncio, sys
    sys.path.insert(0, {tests!r})
    from pathlib import Path
    from annotate_support import app_kwargs
    from lpmtool.annotate import create_app

    async def run():
        corpus = Path({corpus!r})
        app = create_app(corpus, "alice", **app_kwargs(corpus))
        async with app.run_test(size=(120, 36)) as pilot:
            await pilot.press("j", "j", "j", "x")      # clear /0/2 of fx01-01: one saved edit
            print("EDITED", flush=True)
            await asyncio.sleep(120)                  # killed here, never quits cleanly
    asyncio.run(run())
""")


def test_sigkill_right_after_an_edit_keeps_it(tmp_path):
    corpus = make_corpus(tmp_path)
    script = DRIVER.format(tests=str(Path(__file__).parent), corpus=str(corpus))
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=ROOT)
    try:
        line = proc.stdout.readline()
        assert line.strip() == "EDITED", proc.stderr.read()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    assert latest(corpus, "alice")[("fx01-01", "perceptual")]["nodes"]["/0/2"] == []
    # the lock died with the process: the annotator can open the file again and sees the edit
    session, _ = open_session(corpus, "alice", scene_objects=scenes(corpus).scene_objects)
    assert session.symbols("fx01-01", "perceptual", "/0/2") == ()
    session.log.release()


HEADLESS = ["lpmtool.cli", "lpmtool.annotate_core", "lpmtool.annotate_core.agreement", "lpmtool.annotate_core.scene",
            "lpmtool.commands.annotate", "lpmtool.corpus", "lpmtool.language", "lpmtool.symbols", "lpmtool.world",
            "lpmtool.perception", "lpmtool.models", "lpmtool.dcg", "lpmtool.experiments", "lpmtool.evaluation"]


def test_headless_modules_never_import_textual():
    existing = [m for m in HEADLESS if (ROOT / (m.replace(".", "/") + ".py")).exists()
                or (ROOT / m.replace(".", "/") / "__init__.py").exists()]
    code = ("import importlib, json, sys\n"
            f"mods = {existing!r}\n"
            "bad = {}\n"
            "for m in mods:\n"
            "    importlib.import_module(m)\n"
            "    if 'textual' in sys.modules: bad[m] = True; break\n"
            "print(json.dumps({'textual': 'textual' in sys.modules, 'first': list(bad)}))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result == {"textual": False, "first": []}
    assert "lpmtool.cli" in existing and "lpmtool.annotate_core" in existing


def test_agree_command(tmp_path, capsys):
    corpus = make_corpus(tmp_path)
    assert main(["agree", str(corpus)]) == 2
    assert "at least two coders" in capsys.readouterr().err
    for name, symbol in (("alice", "cd:blue"), ("bob", None)):
        s, _ = open_session(corpus, name, scene_objects=scenes(corpus).scene_objects)
        if symbol:
            s.toggle("fx01-01", "perceptual", "/0/2", symbol)
        s.mark_reviewed("fx01-01")
        s.log.release()
    assert main(["agree", str(corpus), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["coders"] == ["alice", "bob"] and out["disagreeing_instructions"] == ["fx01-01"]
    assert {f["space"] for f in out["spaces"]} == {"perceptual", "task"}
    assert main(["agree", str(corpus), "--with-gold"]) == 0
    text = capsys.readouterr().out
    assert "coders: alice, bob, gold" in text and "fx01-01 perceptual /0/2 cd:blue: yes alice" in text
