"""Smaller rooms (issue 28): no file in `lpmtool/` over 600 lines and no function over 80, except Typer command
registrations (a function decorated with ``@<app>.command(...)`` or ``@<app>.callback(...)``: its body is the
command's option declarations). A function that registers commands (``def register(app): @app.command ...``)
is measured without the commands it holds."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "lpmtool"
MAX_FILE_LINES = 600
MAX_FUNCTION_LINES = 80

#: over the limit today, each with who is bringing it under; an entry no longer over it fails the test (delete it)
PENDING: dict[str, str] = {
}

Function = ast.FunctionDef | ast.AsyncFunctionDef


def is_typer_registration(node: Function) -> bool:
    """Whether `node` is decorated with ``<something>.command(...)`` or ``<something>.callback(...)``."""
    for deco in node.decorator_list:
        call = deco.func if isinstance(deco, ast.Call) else deco
        if isinstance(call, ast.Attribute) and call.attr in ("command", "callback"):
            return True
    return False


def function_lines(node: Function) -> int:
    """The lines from ``def`` to the function's last line, less those of the Typer commands defined in it."""
    lines = node.end_lineno - node.lineno + 1
    for child in ast.walk(node):
        if child is not node and isinstance(child, Function) and is_typer_registration(child):
            lines -= child.end_lineno - min([child.lineno] + [d.lineno for d in child.decorator_list]) + 1
    return lines


def long_functions(tree: ast.AST, limit: int = MAX_FUNCTION_LINES) -> list[tuple[str, int, int]]:
    """(name, first line, length) of every function in `tree` over `limit` lines, Typer commands aside."""
    return [(node.name, node.lineno, function_lines(node)) for node in ast.walk(tree)
            if isinstance(node, Function) and not is_typer_registration(node) and function_lines(node) > limit]


def sources() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def over_the_limits() -> dict[str, int]:
    """'path' -> lines of each file over `MAX_FILE_LINES`; 'path name' -> lines of each function over
    `MAX_FUNCTION_LINES` (Typer commands aside)."""
    out = {}
    for p in sources():
        text = p.read_text()
        rel = str(p.relative_to(ROOT))
        if (n := len(text.splitlines())) > MAX_FILE_LINES:
            out[rel] = n
        for name, _, n in long_functions(ast.parse(text, str(p))):
            out[f"{rel} {name}"] = n
    return out


def test_no_file_over_600_lines_and_no_function_over_80():
    over = over_the_limits()
    new = {k: n for k, n in over.items() if k not in PENDING}
    assert not new, "over the limits (files > 600 lines, functions > 80):\n" + "\n".join(
        f"{k} ({n} lines)" for k, n in sorted(new.items()))
    fixed = sorted(set(PENDING) - set(over))
    assert not fixed, f"no longer over the limits: delete from PENDING: {fixed}"


def test_the_measure_catches_a_long_function_and_spares_typer_commands():
    body = "\n".join(f"    x{i} = {i}" for i in range(80))
    long_plain = f"def f():\n{body}\n"
    indented = body.replace("    ", "        ")
    command = f"def register(app):\n    @app.command('x')\n    def x():\n{indented}\n    return app\n"
    assert long_functions(ast.parse(long_plain)) == [("f", 1, 81)]
    assert long_functions(ast.parse(f"def f():\n{body[:-len(' x79 = 79')]}\n")) == []
    assert long_functions(ast.parse(command)) == []
    nested = f"class C:\n    def m(self):\n{indented}\n"
    assert long_functions(ast.parse(nested)) == [("m", 2, 81)]
