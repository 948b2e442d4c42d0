"""The README's "first ten minutes" commands run as written (bash, in a scratch folder, with this venv's
`lpmtool`), and do what the README says they do. The annotation TUI needs a terminal, so its line is checked
by parsing it with the real command and driving the app it starts headless (`App.run_test`), on a copy of the
corpus (the README's command writes corpus/annotators/alice.jsonl).
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

pytestmark = pytest.mark.slow


def first_ten_minutes() -> list[str]:
    text = README.read_text(encoding="utf-8")
    section = text.split("## The first ten minutes", 1)[1]
    block = re.search(r"```bash\n(.*?)```", section, flags=re.S).group(1)
    return [line for line in block.splitlines() if line.strip() and not line.lstrip().startswith("#")]


def test_the_section_has_the_commands_it_promises():
    commands = " ".join(first_ten_minutes())
    for needed in ("lpmtool ground", "--png", "lpmtool shell", "lpmtool annotate"):
        assert needed in commands


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    """Each command but the TUI, run by bash in a scratch folder: (command, completed process) pairs."""
    work = tmp_path_factory.mktemp("readme")
    bin_dir = str(Path(sys.executable).parent)
    out = []
    for line in first_ten_minutes():
        if "lpmtool annotate" in line:
            continue
        command = line.replace(".venv/bin/", bin_dir + "/")
        done = subprocess.run(["bash", "-c", f"set -o pipefail; {command}"], cwd=work, capture_output=True,
                              text=True, timeout=600, env=os.environ | {"COLUMNS": "120"})
        out.append((line, done))
    return work, out


def test_every_command_succeeds(ran):
    _, results = ran
    for line, done in results:
        assert done.returncode == 0, f"{line}\n{done.stderr}"
        assert "Traceback" not in done.stderr, line


def test_the_commands_print_and_draw_what_the_readme_says(ran):
    work, results = ran
    by_command = {line: done.stdout for line, done in results}
    ground = next(out for line, out in by_command.items() if "pick up the green cup" in line)
    assert "status        grounded" in ground
    assert re.search(r"constraint:pick\(c\d+=o\d+\)", ground)  # the answer with both ids
    assert re.search(r"c\d+ \(o\d+\) .* at \(", ground)  # objects as c11 (o12) with their position
    shell = next(out for line, out in by_command.items() if "lpmtool shell" in line)
    assert "status        ambiguous" in shell and "question      which cube" in shell
    assert "status        grounded" in shell
    for png in ("answer.png", "scene01.png", "cube.png"):
        data = (work / png).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n", png


def test_the_annotate_line_starts_the_tui(tmp_path, monkeypatch):
    import asyncio

    line = next(line for line in first_ten_minutes() if "lpmtool annotate" in line)
    args = shlex.split(line)[1:]
    assert args[0] == "annotate"
    corpus = tmp_path / "corpus"
    shutil.copytree(ROOT / "corpus", corpus, ignore=shutil.ignore_patterns("annotators"))
    monkeypatch.setenv("LPMTOOL_CORPUS", str(corpus))

    from typer.main import get_command

    from lpmtool.annotate import create_app
    from lpmtool.cli import app as cli_app

    command = get_command(cli_app).get_command(None, "annotate")
    params = command.make_context("annotate", args[1:]).params  # the README's options are real ones
    assert params["annotator"] == "alice"

    async def drive() -> None:
        app = create_app(None, params["annotator"])
        async with app.run_test(size=(120, 36)) as pilot:
            await pilot.pause()
            assert app.error is None
            await pilot.press("q")

    asyncio.run(drive())
