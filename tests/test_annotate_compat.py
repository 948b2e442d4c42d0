"""The annotation app's uses of Textual internals are all in `lpmtool.annotate.compat`, checked against the pinned
Textual: these tests fail loudly when Textual changes, so the private methods are re-read before anyone relies
on them again."""

from __future__ import annotations

import ast
import inspect
from importlib.metadata import version
from pathlib import Path

import pytest
from textual.app import App, ComposeResult
from textual.widget import Widget
from textual.widgets import DataTable, Footer, Input, Static, Tab, Tabs, Tree

from lpmtool.annotate import compat

ANNOTATE = Path(compat.__file__).parent
REREAD = ("Textual changed: re-read the private methods listed in lpmtool/annotate/compat.py against the new "
          "release, fix them there, then update compat.TEXTUAL_VERSION")


def test_the_installed_textual_is_the_version_the_internals_were_read_in():
    installed = version("textual")
    assert installed == compat.TEXTUAL_VERSION, f"textual {installed} != {compat.TEXTUAL_VERSION}. {REREAD}"


@pytest.mark.parametrize("cls, name, params", compat.PRIVATE_API, ids=lambda v: getattr(v, "__name__", str(v)))
def test_each_private_method_still_has_its_signature(cls, name, params):
    method = getattr(cls, name, None)
    assert method is not None, f"{cls.__name__}.{name} is gone. {REREAD}"
    assert tuple(inspect.signature(method).parameters) == params, f"{cls.__name__}.{name} changed. {REREAD}"


def _textual_private_names() -> set[str]:
    """Underscore names of the Textual classes the app builds on: class attributes and instance attributes."""
    from textual.screen import ModalScreen, Screen
    from textual.scroll_view import ScrollView

    classes = [App, Widget, ScrollView, Input, Tree, DataTable, Static, Footer, Tabs, Tab, Screen, ModalScreen]
    names = {n for c in classes for n in dir(c)}
    for make in (App, Input, lambda: Tree("x"), DataTable, Static, Footer, Tabs, ScrollView, Screen):
        names |= set(vars(make()))
    return {n for n in names if n.startswith("_") and not n.startswith("__")}


def test_no_textual_internal_is_used_outside_the_compat_module():
    private = _textual_private_names()
    used = []
    for path in sorted(ANNOTATE.glob("*.py")):
        if path.name == "compat.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            name = node.attr if isinstance(node, ast.Attribute) else getattr(node, "name", None)
            if isinstance(node, (ast.Attribute, ast.FunctionDef, ast.AsyncFunctionDef)) and name in private:
                used.append(f"{path.name}:{node.lineno}: {name}")
    assert not used, "Textual internals outside lpmtool/annotate/compat.py: " + ", ".join(used)


class _Probe(App):
    def compose(self) -> ComposeResult:
        yield compat.LayoutFreeTree("root", id="tree")
        yield _Intercepting(id="box")


class _Intercepting(compat.KeyInterceptInput):
    taken: list[str] = []

    def intercept_key(self, event) -> bool:
        if event.key in ("escape", "enter"):
            self.taken.append(event.key)
            return True
        return False


@pytest.mark.asyncio
async def test_the_compat_widgets_behave_as_their_docstrings_say(monkeypatch):
    layouts = []
    original = Widget.refresh

    def spy(self, *regions, repaint=True, layout=False, recompose=False):
        if isinstance(self, compat.LayoutFreeTree) and layout:
            layouts.append(self)
        return original(self, *regions, repaint=repaint, layout=layout, recompose=recompose)

    app = _Probe()
    async with app.run_test(size=(60, 20)) as pilot:
        tree = app.query_one("#tree", compat.LayoutFreeTree)
        monkeypatch.setattr(Widget, "refresh", spy)
        tree.clear()
        for n in range(30):
            tree.root.add_leaf(f"leaf {n}")
        tree.root.expand()
        await pilot.pause()
        assert not layouts, "a content change of LayoutFreeTree asked Textual for a layout"
        assert tree.virtual_size.height >= 31 and tree.max_scroll_y > 0  # the scroll limits followed the content
        monkeypatch.setattr(Widget, "refresh", original)

        box = app.query_one("#box", _Intercepting)
        box.focus()
        await pilot.press("a", "b", "escape", "c", "enter")
        assert box.value == "abc" and box.taken == ["escape", "enter"]


def test_files_are_rewritten_only_through_the_packages_atomic_helper():
    """The annotation code replaces files (the resume point, a repaired log) only through `lpmtool.atomic`
    (via `lpmtool.corpus.store`): no temp-file-and-rename of its own."""
    own = {"mkstemp", "NamedTemporaryFile", "replace", "rename", "fsync"}
    paths = [*ANNOTATE.glob("*.py"), *(ANNOTATE.parent / "annotate_core").glob("*.py"),
             ANNOTATE.parent / "commands" / "annotate.py"]
    found = []
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Attribute) and node.attr in own and isinstance(node.value, ast.Name)
                    and node.value.id in ("os", "tempfile", "shutil")):
                found.append(f"{path.name}:{node.lineno}: {node.value.id}.{node.attr}")
    assert not found, "write files through lpmtool.atomic instead: " + ", ".join(found)
