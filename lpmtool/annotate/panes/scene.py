"""Pane 5, the scene: its picture in half blocks with the object ids written on their pixels, and the table of
every object, where the node's objects are chosen (`o`, or Tab to it)."""

from __future__ import annotations

from rich.text import Text
from textual import work
from textual.app import ComposeResult
from textual.css.query import NoMatches
from textual.message import Message
from textual.widgets import Static

from lpmtool.annotate.panes.base import Pane
from lpmtool.annotate.widgets import ObjectTable
from lpmtool.annotate_core.scene import OBJECT_COLUMNS, SceneSource

PICTURE_SIZE = (40, 11)  # cells (width, lines) of the scene picture
OBJECT_WIDTHS = (4, 20, 7, 8, 6, 17)


class ScenePane(Pane):
    """Renders a scene in a worker the first time it is shown (then the source caches it) and says when its
    objects are in (`Loaded`); the object table takes the focus with `o` or Tab (`Entered`) and gives it back with
    Escape (`ObjectTable.Leave`, bubbling)."""

    NUMBER, NAME = 5, "Scene"
    DEFAULT_CSS = """
    ScenePane { layout: horizontal; }
    """

    class Loaded(Message):
        def __init__(self, scene: str, count: int) -> None:
            super().__init__()
            self.scene = scene
            self.count = count

    class Entered(Message):
        pass

    def __init__(self, scenes: SceneSource, **kwargs) -> None:
        super().__init__(**kwargs)
        self.scenes = scenes
        self.shown: str | None = None

    def compose(self) -> ComposeResult:
        yield Static("", id="picture")
        yield ObjectTable(id="objects", cursor_type="none", zebra_stripes=True)

    def on_mount(self) -> None:
        table = self.table
        for label, width in zip(OBJECT_COLUMNS, OBJECT_WIDTHS, strict=True):
            table.add_column(label, width=width)

    @property
    def table(self) -> ObjectTable:
        return self.query_one("#objects", ObjectTable)

    def focus_target(self) -> ObjectTable:
        return self.table

    def show(self, scene: str) -> None:
        if scene == self.shown:
            return
        self.shown = scene
        self.set_title(f"{scene} · rendering …")
        self.query_one("#picture", Static).update(Text(f"rendering scene {scene} …", style="dim"))
        self.table.clear()
        # after the screen is painted: the render (PyBullet, in a thread) must not delay the first frame
        self.call_after_refresh(self._load, scene)

    @work(thread=True, exclusive=True, group="scene")
    def _load(self, scene: str) -> None:
        try:
            objects = self.scenes.objects(scene)
            picture = self.scenes.picture(scene, *PICTURE_SIZE)
            error = None
        except Exception as exc:  # a scene that cannot be rendered must not take the annotation down
            objects, picture, error = [], None, f"{type(exc).__name__}: {exc}"
        self.app.call_from_thread(self._loaded, scene, objects, picture, error)

    def _loaded(self, scene: str, objects: list, picture: list | None, error: str | None) -> None:
        if scene != self.shown:
            return
        try:
            pic = self.query_one("#picture", Static)
        except NoMatches:  # the render finished after the app left the annotation screen (quit, error screen)
            return
        if picture:
            pic.update(Text("\n").join(picture))
        else:
            pic.update(Text(f"scene {scene}: " + (f"no picture ({error})" if error else "no picture"), style="dim"))
        table = self.table
        table.clear()
        for obj in objects:
            table.add_row(*obj.row(), key=obj.id)
        self.set_title(f"{scene} · {len(objects)} objects · o or Tab chooses them")
        self.post_message(self.Loaded(scene, len(objects)))

    def on_descendant_focus(self) -> None:
        table = self.table
        if self.app.focused is table and table.cursor_type != "row":
            table.cursor_type = "row"
            self.post_message(self.Entered())

    def on_descendant_blur(self) -> None:
        if self.app.focused is not self.table:
            self.table.cursor_type = "none"
