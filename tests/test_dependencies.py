"""Every dependency pyproject.toml declares is used by the package, and every third-party module the package
imports is declared (PIL included): an unused pin or a missing one fails here, not on a fresh machine."""

from __future__ import annotations

import ast
import importlib.metadata as metadata
import re
import sys
import tomllib
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: declared for a use that is not an import statement in lpmtool/
INDIRECT = {
    "tabulate": "pandas' DataFrame.to_markdown (the tables) needs it",
}


def _names(deps: list[str]) -> set[str]:
    return {re.split(r"[<>=!~ ;\[]", d, maxsplit=1)[0].lower() for d in deps}


def declared() -> set[str]:
    return _names(tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"])


def extras() -> set[str]:
    """What the optional extras declare (`lpmtool eval --dask` imports distributed only when asked)."""
    groups = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    return _names([d for deps in groups.values() for d in deps])


@cache  # (the source tree does not change during a run)
def imported_top_level() -> frozenset[str]:
    names = set()
    for path in (ROOT / "lpmtool").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names.update(n.name.split(".")[0] for n in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return frozenset(names - set(sys.stdlib_module_names) - {"lpmtool", "__future__"})


@cache
def _packages_distributions() -> dict[str, list[str]]:
    """The installed distributions by top-level module (a scan of every installed package's metadata: once)."""
    return metadata.packages_distributions()


def distribution_of(module: str) -> str:
    dists = _packages_distributions().get(module, [])
    assert dists, f"lpmtool imports {module!r}, which no installed distribution provides"
    return dists[0].lower()


def test_every_imported_module_is_declared():
    missing = {m: distribution_of(m) for m in imported_top_level()
               if distribution_of(m) not in declared() | extras()}
    assert missing == {}, "imported but not declared in pyproject.toml's dependencies"


def test_every_declared_dependency_is_used():
    used = {distribution_of(m) for m in imported_top_level()}
    unused = declared() - used - set(INDIRECT)
    assert unused == set(), "declared in pyproject.toml but never imported by lpmtool/"


def test_the_indirect_uses_are_real():
    source = "\n".join(p.read_text() for p in (ROOT / "lpmtool").rglob("*.py"))
    assert ".to_markdown(" in source  # tabulate
