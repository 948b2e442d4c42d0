"""The layers of docs/ARCHITECTURE.md hold: every import in `lpmtool/` (lazy ones inside functions too) goes to
an area of a lower layer; siblings on one line never import each other; so no cycle between areas exists."""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "lpmtool"

#: imports that break the layers today, each with what removes it; the test fails once one is gone (delete it)
PENDING: dict[tuple[str, str], str] = {}


def layers() -> list[list[str]]:
    """The ```layers block of docs/ARCHITECTURE.md, top layer first."""
    text = (ROOT / "docs" / "ARCHITECTURE.md").read_text()
    block = re.search(r"```layers\n(.*?)```", text, re.S)
    assert block, "docs/ARCHITECTURE.md has no ```layers block"
    return [[a.strip() for a in line.split("|")] for line in block.group(1).splitlines() if line.strip()]


def area_of(module: str) -> str | None:
    """`lpmtool.corpus.guide` -> ``corpus``; None for the package itself."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "lpmtool" else None


def imports() -> list[tuple[str, str, str]]:
    """(importing area, imported area, file:line) for every import of another area in the package."""
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        here = area_of(module.removesuffix(".__init__"))
        if here is None:
            continue  # lpmtool/__init__.py: the package's lazy re-exports sit above every layer
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [n.name for n in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                targets = ([f"lpmtool.{n.name}" for n in node.names] if node.module == "lpmtool"
                           else [node.module])
            else:
                continue
            for target in targets:
                there = area_of(target)
                if there is not None and there != here:
                    out.append((here, there, f"{path.relative_to(ROOT)}:{node.lineno}"))
    return out


def test_every_area_is_in_one_layer():
    listed = [a for layer in layers() for a in layer]
    assert len(listed) == len(set(listed)), "an area is listed twice"
    present = {p.stem for p in PACKAGE.glob("*.py") if p.stem != "__init__"} | {
        p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert present - set(listed) == set(), "areas missing from docs/ARCHITECTURE.md's layers"
    assert set(listed) - present == set(), "docs/ARCHITECTURE.md lists areas that do not exist"


def test_imports_go_down_the_layers_only():
    rank = {a: i for i, layer in enumerate(reversed(layers())) for a in layer}
    wrong = sorted({(a, b, where) for a, b, where in imports()
                    if rank.get(a, -1) <= rank.get(b, -1) and (a, b) not in PENDING})
    assert wrong == [], "imports against the layers of docs/ARCHITECTURE.md:\n" + "\n".join(
        f"  {where}: {a} imports {b}" for a, b, where in wrong)


def test_the_pending_exceptions_are_still_needed():
    seen = {(a, b) for a, b, _ in imports()}
    gone = [f"{a} -> {b} ({why})" for (a, b), why in PENDING.items() if (a, b) not in seen]
    assert gone == [], "no longer imported: delete from PENDING: " + "; ".join(gone)


@pytest.mark.parametrize("low, high", [("world", "perception"), ("perception", "world"),
                                       ("language", "corpus"), ("reference", "corpus")])
def test_the_cuts_the_issue_named(low, high):
    assert not [w for a, b, w in imports() if (a, b) == (low, high)]


def test_the_checker_sees_lazy_imports_and_package_imports(tmp_path, monkeypatch):
    fake = tmp_path / "lpmtool"
    (fake / "world").mkdir(parents=True)
    (fake / "world" / "__init__.py").write_text("")
    (fake / "world" / "x.py").write_text("def f():\n    from lpmtool.perception import y\n"
                                         "from lpmtool import errors, grounder\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", fake)
    assert {(a, b) for a, b, _ in imports()} == {("world", "perception"), ("world", "errors"),
                                                  ("world", "grounder")}
