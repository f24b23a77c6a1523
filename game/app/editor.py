"""The level editor: ``splashbox edit [LEVEL]``.

An arcade View in which a level is built with the mouse, tried at once (F5) and saved (Ctrl+S)
as a level file that ``play`` and ``run`` load unchanged. The level being edited is an immutable
:class:`game.level.Level`; every change makes a new one and keeps the old one in the
:class:`~game.app.editor_model.History`, so undo gives back exactly the level that was there.

Tools (keys and toolbar): S select / move / rotate / resize, L segment, B box, C circle,
P polygon (click the points, Enter closes), E water block, W stream, G goal zone, D drain.
Tab cycles the selected collider's body type, Delete removes the selection, Ctrl+D duplicates
it, the arrow keys nudge it one grid step. Ctrl+Z / Ctrl+Y undo and redo, Ctrl+S saves, F5
test-plays, Ctrl+Q quits. Placing snaps to a 0.05 m grid (Shift held: free; Ctrl+G turns the
grid off). The wheel zooms about the pointer, the right or middle button (or a left drag on
empty space with the select tool) pans, Home fits the world into the window again.

Drawing: every item of the level is turned into triangles once and the whole level is one
vertex buffer drawn in one call; only the item being dragged and the overlays (selection,
handles, the shape being drawn) are made anew each frame.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import arcade
import numpy as np
from arcade.gl import BufferDescription

from game.app.editor_model import (
    GRID,
    History,
    Opened,
    Ref,
    add_item,
    autosave_path,
    autosave_text,
    clamp_to_world,
    cycle_field,
    describe,
    drag_handle,
    get_item,
    handles,
    has_item,
    item_fields,
    level_fields,
    make_block,
    make_box,
    make_circle,
    make_polygon,
    make_segment,
    make_stream,
    make_zone,
    move_by_drag,
    moved,
    next_body,
    pick,
    polygon_centroid,
    problem,
    problem_ref,
    read_autosave,
    remove_item,
    replace_item,
    set_field,
    snap_point,
)
from game.app.editor_panel import BAND_BACK, PANEL_BACK, PANEL_PX, TOOLBAR_PX, Panel, Toolbar, UIMessageBox, make_ui
from game.app.editor_shapes import (
    HANDLE,
    HANDLE_EDGE,
    PREVIEW,
    PROBLEM,
    SELECTED,
    WORLD_EDGE,
    grid_triangles,
    handle_triangles,
    highlight_triangles,
    item_triangles,
    line_triangles,
    motion_triangles,
    pack,
)
from game.app.hud import DIM, FONT, GOOD, RECORD, TEXT, WARN
from game.app.play_view import PlayView
from game.level import Collider, Level, LevelError, save_level, write_atomic
from game.render.camera import Camera
from game.render.scene import BACKGROUND, GOAL_EDGE, WORLD, arcade_camera, percent
from game.render.shapes import fan_triangles, outline_triangles, ring

STATUS_PX = 46  # the status band at the bottom: the level's problem, messages, the pointer
AUTOSAVE_SECONDS = 10.0  # an unsaved change is written to the autosave this long after it
PICK_PX = 6.0  # how near (pixels) the pointer must be to an item to pick it
HANDLE_PX = 9.0  # ... and to a handle to drag it
ZOOM_STEP = 1.2
MIN_ZOOM, MAX_ZOOM = 0.05, 100.0
MESSAGE_SECONDS = 8.0
MAX_LABELS = 64

TOOLS = (
    ("select", "S", "Select"),
    ("segment", "L", "Segment"),
    ("box", "B", "Box"),
    ("circle", "C", "Circle"),
    ("polygon", "P", "Polygon"),
    ("block", "E", "Block"),
    ("stream", "W", "Stream"),
    ("goal", "G", "Goal"),
    ("drain", "D", "Drain"),
)
TOOL_KEYS = {getattr(arcade.key, key): name for name, key, _ in TOOLS}
TOOL_NAMES = {name: label for name, _, label in TOOLS}
HINTS = {
    "select": "click: select   drag: move   handles: resize / rotate   Tab: body type   Delete: remove",
    "segment": "press, drag, release: a wall segment",
    "box": "drag a rectangle: a box",
    "circle": "press at the centre, drag out the radius: a circle",
    "polygon": "click the points, Enter (or a click on the first point) closes, Backspace removes the last",
    "block": "drag a rectangle: water there at the start",
    "stream": "press at the nozzle, drag the direction (longer: faster): a stream of water",
    "goal": "drag a rectangle: a goal zone, to be filled with water",
    "drain": "drag a rectangle: a drain, which removes the water entering it",
}
KEYS_HINT = ("Ctrl+Z undo  Ctrl+Y redo  Ctrl+S save  F5 play  Ctrl+D duplicate  wheel zoom  "
             "right drag pan  Home fit  Shift free placing")
CREATE_TOOLS = ("segment", "box", "circle", "block", "stream", "goal", "drain")


@dataclass(frozen=True)
class EditCamera(Camera):
    """The game's letterbox camera over the part of the window the toolbar, the panel and the
    status band leave free, zoomed by ``zoom`` and moved by ``pan`` (pixels)."""

    right: float = PANEL_PX
    bottom: float = STATUS_PX
    zoom: float = 1.0
    pan: tuple[float, float] = (0.0, 0.0)

    def free(self) -> tuple[float, float, float, float]:
        """The free area: left, right, bottom, top (window pixels)."""
        w, h = self.window_size
        x0, y0 = self.margin, self.bottom + self.margin
        x1 = max(w - self.right - self.margin, x0 + 1.0)
        y1 = max(h - self.top - self.margin, y0 + 1.0)
        return (x0, x1, y0, y1)

    @property
    def scale(self) -> float:
        x0, x1, y0, y1 = self.free()
        ww, wh = self.world_size
        return min((x1 - x0) / ww, (y1 - y0) / wh) * self.zoom

    @property
    def origin(self) -> tuple[float, float]:
        x0, x1, y0, y1 = self.free()
        s = self.scale
        ww, wh = self.world_size
        return (0.5 * (x0 + x1) - 0.5 * ww * s + self.pan[0], 0.5 * (y0 + y1) - 0.5 * wh * s + self.pan[1])


class TriangleBuffer:
    """Coloured triangles in one GPU vertex buffer, drawn with one call."""

    def __init__(self, ctx):
        self.ctx = ctx
        self.program = ctx.line_generic_with_colors_program
        self.buffer = None
        self.geometry = None
        self.capacity = 0
        self.count = 0

    def set(self, vertices: np.ndarray, colors: np.ndarray) -> None:
        n = len(vertices)
        self.count = n
        if n == 0:
            return
        data = np.empty((n, 6), dtype=np.float32)
        data[:, :2] = vertices
        data[:, 2:] = colors
        if n > self.capacity:
            self.capacity = max(n, 2 * self.capacity, 4096)
            self.buffer = self.ctx.buffer(reserve=self.capacity * 24)
            self.geometry = self.ctx.geometry([BufferDescription(self.buffer, "2f 4f", ("in_vert", "in_color"))])
        self.buffer.write(data.tobytes())

    def draw(self) -> None:
        if self.count:
            with self.ctx.enabled(self.ctx.BLEND):
                self.geometry.render(self.program, mode=self.ctx.TRIANGLES, vertices=self.count)


@dataclass
class Gesture:
    """A mouse drag in progress: making an item, moving one, dragging a handle, or panning."""

    kind: str  # "create", "move", "handle" or "pan"
    start: tuple[float, float]  # world point where it began (placed, for "create")
    screen: tuple[float, float]
    before: Level | None = None
    ref: Ref | None = None
    item: Any = None
    handle: str = ""
    now: tuple[float, float] | None = None
    pan: tuple[float, float] = (0.0, 0.0)
    button: int = arcade.MOUSE_BUTTON_LEFT


def _fit(text: str, chars: int) -> str:
    """``text`` cut to ``chars`` characters (with an ellipsis) so that it fits its line."""
    return text if len(text) <= chars else text[: chars - 1] + "\u2026"


def _same_items(old: tuple, new: tuple, skip: int | None) -> bool:
    """Whether two item tuples hold the very same objects (but at ``skip``)."""
    if old is new:
        return True
    if len(old) != len(new):
        return False
    return all(a is b for k, (a, b) in enumerate(zip(old, new)) if k != skip)


class EditorView(arcade.View):
    """The editor on ``opened`` (see :func:`game.app.editor_model.open_for_editing`).

    ``on_exit`` is called when the editor quits (default: close the window). ``preparation``
    (a :class:`game.app.preparation.Preparation`) is the simulation kernels' compile, running while
    the level is edited: F5 before it is done waits for it in a
    :class:`~game.app.loading.LoadingView`.
    """

    def __init__(self, opened: Opened, *, window=None, autosave_seconds: float = AUTOSAVE_SECONDS,
                 on_exit=None, preparation=None):
        super().__init__(window)
        self.opened = opened
        self.preparation = preparation
        self.save_path = Path(opened.save_path)
        self.history = History(opened.level)
        # the level as it is on disk; None: nothing saved yet that the level matches (an import)
        self.clean: Level | None = opened.saved if opened.saved is not None else (
            None if opened.imported else opened.level)
        self.tool = "select"
        self.selection: Ref | None = None
        self.snapping = True
        self.zoom = 1.0
        self.pan = (0.0, 0.0)
        self.gesture: Gesture | None = None
        self.polygon: list[tuple[float, float]] = []
        self.pointer: tuple[float, float] | None = None  # world, placed as the tool would place it
        self.free_pointer = False
        self.message = ""
        self.message_color = TEXT
        self.message_until = 0.0
        self.autosave_seconds = autosave_seconds
        self.autosave_file = autosave_path(self.save_path)
        self.autosaved: Level | None = None
        self.unsaved_for = 0.0
        self.on_exit = on_exit or self._close_window
        self.dialog: UIMessageBox | None = None
        self.dialog_kind: str | None = None
        self.closed = False
        self._pending_autosave: Level | None = None
        self._dirty_known: tuple | None = None
        self._problem_for: Level | None = None
        self._problem: LevelError | None = None
        # drawing caches
        self.static: TriangleBuffer | None = None
        self.overlay: TriangleBuffer | None = None
        self.grid: TriangleBuffer | None = None
        self._static_key: tuple | None = None
        self._grid_key: tuple | None = None
        self._parts: dict[int, tuple[Any, float, list]] = {}
        self.static_builds = 0
        self.labels: list[arcade.Text] = []
        self.ui, root = make_ui(self.window)
        self.toolbar = Toolbar(root, TOOLS, self.set_tool, [
            ("undo", "Undo", self.undo), ("redo", "Redo", self.redo), ("snap", "Grid on", self.toggle_snap),
            ("save", "Save", self.save), ("play", "F5 Play", self.test_play)])
        self.panel = Panel(root, self._commit_field, self._cycle_field)
        self.status_problem = arcade.Text("", 0, 0, RECORD, 10, font_name=FONT)
        self.status_message = arcade.Text("", 0, 0, TEXT, 10, font_name=FONT)
        self.status_file = arcade.Text("", 0, 0, DIM, 10, font_name=FONT)
        self.status_dirty = arcade.Text("", 0, 0, DIM, 10, font_name=FONT)
        self.status_info = arcade.Text("", 0, 0, DIM, 10, font_name=FONT, anchor_x="right")
        self._caption = ""
        if opened.imported:
            notes = "; ".join(opened.notes)
            self.say(f"imported {opened.source}; Ctrl+S saves it as {self.save_path}"
                     + (f". Notes: {notes}" if notes else ""), WARN if notes else GOOD, seconds=30.0)
        elif opened.saved is None:
            self.say(f"new level: Ctrl+S saves it as {self.save_path}", GOOD)
        self._offer_autosave()
        self._sync_ui()

    # -- state ------------------------------------------------------------------------------
    @property
    def level(self) -> Level:
        return self.history.level

    @property
    def dirty(self) -> bool:
        """Whether the level differs from what is saved (an import is unsaved until saved)."""
        level, clean = self.level, self.clean
        if clean is None:
            return True
        if level is clean:
            return False
        known = self._dirty_known
        if known is None or known[0] is not level or known[1] is not clean:
            known = self._dirty_known = (level, clean, level != clean)  # compared once per change
        return known[2]

    @property
    def selected(self) -> Any:
        return get_item(self.level, self.selection) if has_item(self.level, self.selection) else None

    @property
    def problem(self) -> LevelError | None:
        """Why the level could not be saved or played now (None: it can)."""
        if self._problem_for is not self.level:
            self._problem = problem(self.level, str(self.save_path))
            self._problem_for = self.level
        return self._problem

    @property
    def camera(self) -> EditCamera:
        return EditCamera(self.level.world.size, self.window.get_size(), top=TOOLBAR_PX, zoom=self.zoom,
                          pan=self.pan)

    @property
    def pixel_ratio(self) -> float:
        return self.window.get_framebuffer_size()[0] / max(self.window.width, 1)

    def say(self, text: str, color=TEXT, seconds: float = MESSAGE_SECONDS) -> None:
        self.message = text
        self.message_color = color
        self.message_until = time.monotonic() + seconds

    def change(self, level: Level, label: str) -> bool:
        """Make ``level`` the level (one undo step); False when nothing changed."""
        if not self.history.set(level, label):
            return False
        self._after_change()
        return True

    def _after_change(self) -> None:
        if not has_item(self.level, self.selection):
            self.selection = None
        self._sync_ui()

    # -- the UI widgets -----------------------------------------------------------------------
    def _sync_ui(self) -> None:
        item = self.selected
        if item is None:
            title, hint, fields = "Level", "nothing selected: the level's own settings", level_fields(self.level)
        else:
            title = describe(item)
            hint = f"{self.selection.section}[{self.selection.index}]"
            if isinstance(item, Collider) and item.kind != "segment":
                hint += "   Tab: body type"
            fields = item_fields(item)
        self.panel.show(title, hint, fields)
        self.toolbar.show(self.tool, {"snap": "Grid on" if self.snapping else "Grid off",
                                      "save": "Save *" if self.dirty else "Save"},
                          enabled={"undo": self.history.can_undo, "redo": self.history.can_redo})

    def _commit_field(self, field, text: str) -> bool:
        item = self.selected
        try:
            new = set_field(item if item is not None else self.level, field, text)
        except ValueError as err:
            self.say(f"{field.label}: {err}", RECORD)
            return False
        level = replace_item(self.level, self.selection, new) if item is not None else new
        self.change(level, f"set {field.label}")
        return True

    def _cycle_field(self, field) -> None:
        item = self.selected
        new = cycle_field(item if item is not None else self.level, field)
        level = replace_item(self.level, self.selection, new) if item is not None else new
        self.change(level, f"set {field.label}")

    def on_show_view(self) -> None:
        self.ui.enable()

    def on_hide_view(self) -> None:
        self.ui.disable()

    # -- commands -----------------------------------------------------------------------------
    def set_tool(self, name: str) -> None:
        self._cancel_gesture()
        self.tool = name
        self._sync_ui()

    def toggle_snap(self) -> None:
        self.snapping = not self.snapping
        self.say(f"grid snapping {'on' if self.snapping else 'off'} ({GRID:g} m)", TEXT)
        self._sync_ui()

    def _cancel_gesture(self) -> None:
        g = self.gesture
        if g is not None and g.kind in ("move", "handle"):
            self.history.preview(g.before)
        self.gesture = None
        self.polygon = []

    def _finish_pending(self) -> None:
        """Before a command: apply the field being typed in, drop a half-made gesture."""
        self.panel.finish_typing()
        self._cancel_gesture()

    def undo(self) -> None:
        self._step_history(self.history.undo, "undone", "nothing to undo")

    def redo(self) -> None:
        self._step_history(self.history.redo, "redone", "nothing to redo")

    def _step_history(self, step, done: str, nothing: str) -> None:
        self._finish_pending()
        before = self.level
        label = step()
        if label is None:
            self.say(nothing, WARN)
            return
        ref = self.selection
        if ref is not None and len(getattr(before, ref.section)) != len(getattr(self.level, ref.section)):
            self.selection = None  # items were added or removed: the index may now be another item's
        self._after_change()
        self.say(f"{done}: {label}")

    def delete_selection(self) -> None:
        item = self.selected
        if item is None:
            self.say("nothing selected to delete", WARN)
            return
        self.change(remove_item(self.level, self.selection), f"delete {describe(item)}")
        self.selection = None
        self._sync_ui()

    def duplicate_selection(self) -> None:
        item = self.selected
        if item is None:
            self.say("nothing selected to duplicate", WARN)
            return
        copy = moved(item, 2 * GRID, -2 * GRID)
        if getattr(copy, "id", None) is not None:
            copy = replace(copy, id=None)
        level, ref = add_item(self.level, self.selection.section, copy)
        self.change(level, f"duplicate {describe(item)}")
        self.selection = ref
        self._sync_ui()

    def cycle_body(self) -> None:
        item = self.selected
        if not isinstance(item, Collider):
            self.say("Tab changes the body type of the selected collider", WARN)
            return
        new = next_body(item)
        if new is None:
            self.say("a segment is always static", WARN)
            return
        self.change(replace_item(self.level, self.selection, new), f"body {new.body}")

    def nudge(self, dx: float, dy: float) -> None:
        item = self.selected
        if item is not None:
            self.change(replace_item(self.level, self.selection, moved(item, dx, dy)), "nudge")

    def save(self) -> bool:
        """Write the level (atomically; only a level that loads back the same). The editor says
        why when it is not saved, and the file on disk stays as it was."""
        self._finish_pending()
        level = self.level
        try:
            save_level(level, self.save_path)
        except LevelError as err:
            self.say(f"not saved: {err}", RECORD, seconds=30.0)
            return False
        self.clean = level
        self._remove_autosave()
        self.say(f"saved {self.save_path}", GOOD)
        self._sync_ui()
        return True

    def test_play(self) -> bool:
        """F5: play the level as it is now, with the game's simulation and renderer."""
        self._finish_pending()
        err = self.problem
        if err is not None:
            self.say(f"cannot play: {err}", RECORD, seconds=20.0)
            return False
        if self.preparation is not None and not self.preparation.ready_for(self.level.fluid.solver):
            from game.app.loading import LoadingView

            self.preparation.add(self.level.fluid.solver)
            level = self.level
            self.window.show_view(LoadingView(self.preparation, lambda: EditorPlayView(self, level),
                                              what="the test play", back=self, solver=level.fluid.solver,
                                              window=self.window))
            return True
        try:
            view = EditorPlayView(self, self.level)
        except Exception as exc:  # the simulation refused the level: say so, keep editing
            self.say(f"cannot play: {exc}", RECORD, seconds=20.0)
            return False
        self.window.show_view(view)
        return True

    def fit_view(self) -> None:
        self.zoom, self.pan = 1.0, (0.0, 0.0)

    def zoom_at(self, screen, factor: float) -> None:
        """Zoom by ``factor`` keeping the world point under ``screen`` (window pixels) in place."""
        camera = self.camera
        before = camera.screen_to_world(screen)
        zoom = min(max(self.zoom * factor, MIN_ZOOM), MAX_ZOOM)
        fresh = replace(camera, zoom=zoom, pan=(0.0, 0.0))
        ox, oy = fresh.origin
        s = fresh.scale
        self.zoom = zoom
        self.pan = (screen[0] - s * before[0] - ox, screen[1] - s * before[1] - oy)

    # -- quitting, dialogs, the autosave --------------------------------------------------------
    def request_quit(self) -> None:
        """Quit, asking first when there are unsaved changes."""
        if self.dialog is not None or self.closed:
            return
        self._finish_pending()
        if self.dirty:
            self._open_dialog("quit", f"{self.save_path.name} has unsaved changes.\n\n"
                              "Save them before quitting?   (S save, D discard, Esc keep editing)",
                              ("Save", "Discard", "Cancel"))
            return
        self._quit()

    def on_close(self) -> bool:
        """The window's close button: ask first when there are unsaved changes."""
        self.request_quit()
        return True  # the editor closes the window itself once it may

    def _quit(self) -> None:
        self._remove_autosave()
        self.closed = True
        self.ui.disable()
        self.on_exit()

    def _close_window(self) -> None:
        self.window.close()

    def _open_dialog(self, kind: str, text: str, buttons: tuple[str, ...]) -> None:
        box = UIMessageBox(width=460, height=200, message_text=text, buttons=buttons)
        box.on_action = lambda event: self._answer(event.action)
        self.ui.add(box, layer=1)
        self.dialog, self.dialog_kind = box, kind

    def _close_dialog(self) -> None:
        if self.dialog is not None and self.dialog.parent is not None:
            self.dialog.parent.remove(self.dialog)
        self.dialog, self.dialog_kind = None, None

    def _answer(self, choice: str) -> None:
        kind = self.dialog_kind
        self._close_dialog()
        if kind == "quit":
            if choice == "Save":
                if self.save():
                    self._quit()
            elif choice == "Discard":
                self._quit()
        elif kind == "restore":
            if choice == "Restore":
                self._restore_autosave()
            else:
                self._remove_autosave()
                self.say("autosave discarded", TEXT)

    def _dialog_key(self, symbol: int) -> None:
        key = arcade.key
        if self.dialog_kind == "quit":
            choice = {key.S: "Save", key.ENTER: "Save", key.D: "Discard", key.Q: "Discard",
                      key.ESCAPE: "Cancel", key.C: "Cancel"}.get(symbol)
        else:
            choice = {key.R: "Restore", key.ENTER: "Restore", key.D: "Discard"}.get(symbol)
        if choice is not None:
            self._answer(choice)

    def _offer_autosave(self) -> None:
        path = self.autosave_file
        if not path.is_file():
            return
        try:
            kept = read_autosave(path)
        except LevelError as err:
            self.say(f"an autosave was found but cannot be restored: {err}", RECORD, seconds=30.0)
            return
        if kept == self.level:
            self._remove_autosave()
            return
        self._pending_autosave = replace(kept, path=str(self.save_path))
        when = time.strftime("%Y-%m-%d %H:%M", time.localtime(path.stat().st_mtime))
        self._open_dialog("restore", f"Changes to {self.save_path.name} from {when} were not saved "
                          "(the editor did not quit normally).\n\nRestore them?   (R restore, D discard)",
                          ("Restore", "Discard"))

    def _restore_autosave(self) -> None:
        level = self._pending_autosave
        self.change(level, "restore the autosave")
        self.autosaved = level
        self.say(f"restored the unsaved changes from {self.autosave_file.name}", GOOD)

    def write_autosave(self) -> bool:
        """Write the level to the autosave beside its file (atomically)."""
        try:
            write_atomic(self.autosave_file, autosave_text(self.level))
        except LevelError as err:
            self.say(f"autosave failed: {err}", RECORD)
            self.unsaved_for = 0.0
            return False
        self.autosaved = self.level
        self.unsaved_for = 0.0
        return True

    def _remove_autosave(self) -> None:
        self.autosaved = None
        self.unsaved_for = 0.0
        try:
            self.autosave_file.unlink()
        except FileNotFoundError:
            pass
        except OSError as err:
            self.say(f"cannot remove the autosave {self.autosave_file}: {err.strerror or err}", WARN)

    def _tick_autosave(self, delta_time: float) -> None:
        if self.dialog_kind == "restore" or self.closed:
            return
        if not self.dirty:
            if self.autosaved is not None:
                self._remove_autosave()
            return
        if self.autosaved is self.level:
            self.unsaved_for = 0.0
            return
        self.unsaved_for += delta_time
        if self.unsaved_for >= self.autosave_seconds:
            self.write_autosave()

    def on_update(self, delta_time: float) -> None:
        self._tick_autosave(delta_time)

    # -- the mouse --------------------------------------------------------------------------
    def in_canvas(self, x: float, y: float) -> bool:
        w, h = self.window.get_size()
        return x < w - PANEL_PX and STATUS_PX < y < h - TOOLBAR_PX

    def _place(self, world, snapping: bool) -> tuple[float, float]:
        """A world point as the tools place it: inside the world, on the grid when snapping."""
        w = self.level.world
        return snap_point(clamp_to_world(snap_point(clamp_to_world(world, w), snapping), w), False)

    def _handle_at(self, x: float, y: float) -> str | None:
        item = self.selected
        if item is None:
            return None
        camera = self.camera
        best = None
        for name, point in handles(item, 1.0 / camera.scale):
            sx, sy = camera.world_to_screen(point)
            d = math.hypot(sx - x, sy - y)
            if d <= HANDLE_PX and (best is None or d < best[0]):
                best = (d, name)
        return best[1] if best else None

    def on_mouse_press(self, x: int, y: int, button: int, modifiers: int) -> None:
        if self.dialog is not None or not self.in_canvas(x, y):
            return
        self.panel.finish_typing()
        camera = self.camera
        world = camera.screen_to_world((x, y))
        snapping = self.snapping and not modifiers & arcade.key.MOD_SHIFT
        if button in (arcade.MOUSE_BUTTON_RIGHT, arcade.MOUSE_BUTTON_MIDDLE):
            if self.gesture is None:
                self.gesture = Gesture("pan", world, (x, y), pan=self.pan, button=button)
            return
        if button != arcade.MOUSE_BUTTON_LEFT or self.gesture is not None:
            return
        if self.tool == "select":
            handle = self._handle_at(x, y)
            if handle is not None:
                self.gesture = Gesture("handle", world, (x, y), before=self.level, ref=self.selection,
                                       item=self.selected, handle=handle)
                return
            ref = pick(self.level, world, PICK_PX / camera.scale)
            self.selection = ref
            self._sync_ui()
            if ref is None:
                self.gesture = Gesture("pan", world, (x, y), pan=self.pan)
            else:
                self.gesture = Gesture("move", world, (x, y), before=self.level, ref=ref, item=self.selected)
            return
        point = self._place(world, snapping)
        if self.tool == "polygon":
            if len(self.polygon) >= 3:
                sx, sy = camera.world_to_screen(self.polygon[0])
                if math.hypot(sx - x, sy - y) <= HANDLE_PX:
                    self.close_polygon()
                    return
            self.polygon.append(point)
            self.pointer = point
            return
        self.gesture = Gesture("create", point, (x, y), now=point)

    def on_mouse_motion(self, x: int, y: int, dx: int, dy: int) -> None:
        self._track(x, y, snapping=self.snapping)

    def _track(self, x: float, y: float, snapping: bool) -> None:
        self.pointer = self._place(self.camera.screen_to_world((x, y)), snapping)
        self.free_pointer = not snapping

    def on_mouse_drag(self, x: int, y: int, dx: int, dy: int, buttons: int, modifiers: int) -> None:
        snapping = self.snapping and not modifiers & arcade.key.MOD_SHIFT
        self._track(x, y, snapping)
        g = self.gesture
        if g is None:
            return
        if g.kind == "pan":
            self.pan = (g.pan[0] + x - g.screen[0], g.pan[1] + y - g.screen[1])
            return
        world = self.camera.screen_to_world((x, y))
        if g.kind == "create":
            g.now = self._place(world, snapping)
        elif g.kind == "move":
            self.history.preview(replace_item(g.before, g.ref, move_by_drag(g.item, g.start, world, snapping)))
        elif g.kind == "handle":
            new = drag_handle(g.item, g.handle, g.start, world, snapping)
            self.history.preview(replace_item(g.before, g.ref, new))
        self._sync_ui()

    def on_mouse_release(self, x: int, y: int, button: int, modifiers: int) -> None:
        g = self.gesture
        if g is None or button != g.button:
            return
        self.gesture = None
        if g.kind == "pan":
            return
        if g.kind in ("move", "handle"):
            label = f"{'move' if g.kind == 'move' else 'reshape'} {describe(g.item)}"
            if self.history.commit(g.before, label):
                self._after_change()
            return
        snapping = self.snapping and not modifiers & arcade.key.MOD_SHIFT
        item = self._make(g.start, g.now or g.start, snapping)
        if item is None:
            self.say(f"drag to draw a {TOOL_NAMES[self.tool].lower()}", WARN)
            return
        self._add(item)

    def _make(self, a, b, snapping: bool) -> Any:
        tool = self.tool
        if tool == "segment":
            return make_segment(a, b)
        if tool == "box":
            return make_box(a, b)
        if tool == "circle":
            return make_circle(a, b, snapping)
        if tool == "block":
            return make_block(a, b)
        if tool == "stream":
            return make_stream(a, b)
        if tool in ("goal", "drain"):
            return make_zone(tool, a, b)
        return None

    def _add(self, item) -> None:
        section = "colliders" if isinstance(item, Collider) else (
            "zones" if item.kind in ("goal", "drain") else "emitters")
        level, ref = add_item(self.level, section, item)
        self.change(level, f"add {describe(item)}")
        self.selection = ref
        self._sync_ui()
        self.say(f"added {describe(item)}", GOOD)

    def close_polygon(self) -> None:
        item = make_polygon(self.polygon)
        if item is None:
            self.say("a polygon needs at least 3 points", WARN)
            return
        self.polygon = []
        self._add(item)

    def on_mouse_scroll(self, x: int, y: int, scroll_x: float, scroll_y: float) -> None:
        if self.dialog is None and self.in_canvas(x, y) and scroll_y:
            self.zoom_at((x, y), ZOOM_STEP ** scroll_y)

    # -- the keyboard -----------------------------------------------------------------------
    def on_key_press(self, symbol: int, modifiers: int) -> None:
        key = arcade.key
        if self.dialog is not None:
            self._dialog_key(symbol)
            return
        ctrl = modifiers & (key.MOD_CTRL | key.MOD_COMMAND)
        if self.panel.typing:  # the keys are the field's, but for saving and playing
            if ctrl and symbol == key.S:
                self.save()
            elif symbol == key.F5:
                self.test_play()
            return
        if ctrl:
            if symbol == key.Z:
                self.redo() if modifiers & key.MOD_SHIFT else self.undo()
            elif symbol == key.Y:
                self.redo()
            elif symbol == key.S:
                self.save()
            elif symbol == key.D:
                self.duplicate_selection()
            elif symbol == key.G:
                self.toggle_snap()
            elif symbol == key.Q:
                self.request_quit()
            return
        if symbol == key.F5:
            self.test_play()
        elif symbol in TOOL_KEYS:
            self.set_tool(TOOL_KEYS[symbol])
        elif symbol in (key.ENTER, key.NUM_ENTER) and self.tool == "polygon":
            self.close_polygon()
        elif symbol == key.ESCAPE:
            if self.gesture is not None or self.polygon:
                self._cancel_gesture()
            elif self.selection is not None:
                self.selection = None
                self._sync_ui()
        elif symbol == key.TAB:
            self.cycle_body()
        elif symbol == key.BACKSPACE and self.polygon:
            self.polygon.pop()
        elif symbol in (key.DELETE, key.BACKSPACE):
            self.delete_selection()
        elif symbol in (key.PLUS, key.EQUAL, key.NUM_ADD):
            self.zoom_at(self._canvas_centre(), ZOOM_STEP)
        elif symbol in (key.MINUS, key.NUM_SUBTRACT):
            self.zoom_at(self._canvas_centre(), 1.0 / ZOOM_STEP)
        elif symbol == key.HOME:
            self.fit_view()
        elif symbol in (key.LEFT, key.RIGHT, key.UP, key.DOWN):
            step = 0.001 if modifiers & key.MOD_SHIFT else GRID
            dx = {key.LEFT: -step, key.RIGHT: step}.get(symbol, 0.0)
            dy = {key.DOWN: -step, key.UP: step}.get(symbol, 0.0)
            self.nudge(dx, dy)

    def _canvas_centre(self) -> tuple[float, float]:
        x0, x1, y0, y1 = self.camera.free()
        return (0.5 * (x0 + x1), 0.5 * (y0 + y1))

    # -- drawing --------------------------------------------------------------------------------
    def _item_parts(self, item, px: float) -> list:
        cached = self._parts.get(id(item))
        if cached is not None and cached[0] is item and cached[1] == px:
            return cached[2]
        parts = item_triangles(item, px)
        self._parts[id(item)] = (item, px, parts)
        return parts

    def _draw_static(self, px: float, skip: Ref | None) -> None:
        """The whole level but the item being dragged: one vertex buffer, made again only when
        the level (or the zoom) changes, from per-item triangles kept between changes."""
        level = self.level
        sections = ("zones", "emitters", "colliders")
        old = self._static_key
        fresh = old is not None and old[0] == px and old[1] == skip and all(
            _same_items(o, getattr(level, s), skip.index if skip is not None and skip.section == s else None)
            for o, s in zip(old[2], sections))
        if not fresh:
            parts, used = [], set()
            for section in sections:
                for index, item in enumerate(getattr(level, section)):
                    if skip is not None and skip.section == section and skip.index == index:
                        continue
                    parts += self._item_parts(item, px)
                    used.add(id(item))
            self._parts = {k: v for k, v in self._parts.items() if k in used}
            self.static.set(*pack(parts))
            self._static_key = (px, skip, tuple(getattr(level, s) for s in sections))
            self.static_builds += 1
        self.static.draw()

    def _draw_grid(self, camera: EditCamera, px: float) -> None:
        key = (camera.window_size, camera.zoom, camera.pan, self.level.world.size)
        if key != self._grid_key:
            self.grid.set(*pack(grid_triangles(camera.visible_world(), self.level.world.size, GRID, px)))
            self._grid_key = key
        self.grid.draw()

    def _overlay_parts(self, px: float) -> list:
        level = self.level
        w, h = level.world.size
        outline = np.array([(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)])
        closed = level.world.bounds == "closed"
        parts = [(outline_triangles(outline, (4.0 if closed else 1.0) * px), WORLD_EDGE if closed else DIM)]
        g = self.gesture
        if g is not None and g.kind in ("move", "handle") and has_item(level, g.ref):
            parts += item_triangles(get_item(level, g.ref), px)
        err_ref = problem_ref(self._problem if self._problem_for is level else None)
        if has_item(level, err_ref):
            parts += highlight_triangles(get_item(level, err_ref), px, PROBLEM)
        item = self.selected
        if item is not None:
            parts += motion_triangles(item, px)
            parts += highlight_triangles(item, px, SELECTED)
            if self.tool == "select":
                spots = handles(item, px)
                parts += handle_triangles([p for name, p in spots if name != "rotate"], px)
                for name, p in spots:
                    if name == "rotate":  # a round handle on a stalk turns the shape
                        anchor = polygon_centroid(item.points) if item.kind == "polygon" else item.center
                        parts.append((line_triangles([anchor, p], px), HANDLE_EDGE))
                        parts.append((fan_triangles(ring(p, 6.0 * px, 20)), HANDLE_EDGE))
                        parts.append((fan_triangles(ring(p, 4.5 * px, 20)), HANDLE))
        if g is not None and g.kind == "create" and g.now is not None:
            made = self._make(g.start, g.now, self.snapping and not self.free_pointer)
            if made is not None:
                parts += item_triangles(made, px) + highlight_triangles(made, px, PREVIEW)
            else:
                parts.append((line_triangles([g.start, g.now], 2.0 * px), PREVIEW))
        if self.polygon:
            chain = self.polygon + ([self.pointer] if self.pointer is not None else [])
            parts.append((line_triangles(chain, 2.0 * px), PREVIEW))
            parts += handle_triangles(self.polygon, px, 4.0)
        if self.pointer is not None and self.tool != "select":
            x, y = self.pointer
            s = 6.0 * px
            parts.append((line_triangles([(x - s, y), (x + s, y)], px), PREVIEW))
            parts.append((line_triangles([(x, y - s), (x, y + s)], px), PREVIEW))
        return parts

    def on_draw(self) -> None:
        if self.static is None:
            ctx = self.window.ctx
            self.static, self.overlay, self.grid = TriangleBuffer(ctx), TriangleBuffer(ctx), TriangleBuffer(ctx)
        if self.gesture is None:
            _ = self.problem  # check the level again after a change (not while dragging)
        camera = self.camera
        px = 1.0 / camera.scale
        self.clear(color=BACKGROUND)
        arcade_camera(camera, self.pixel_ratio).use()
        w, h = self.level.world.size
        arcade.draw_lrbt_rectangle_filled(0.0, w, 0.0, h, WORLD)
        self._draw_grid(camera, px)
        g = self.gesture
        skip = g.ref if g is not None and g.kind in ("move", "handle") else None
        # the level's triangles are made for the zoom rounded to steps of 1.4x, so that zooming
        # makes them again only every other step of the wheel
        self._draw_static(2.0 ** (round(math.log2(px) * 2.0) / 2.0), skip)
        self.overlay.set(*pack(self._overlay_parts(px)))
        self.overlay.draw()
        self.window.default_camera.use()
        self._draw_labels(camera)
        self._draw_bands()
        self.ui.draw()
        self._update_caption()

    def _draw_labels(self, camera: EditCamera) -> None:
        goals = 0
        zones = self.level.zones[:MAX_LABELS]
        while len(self.labels) < len(zones):
            self.labels.append(arcade.Text("", 0, 0, GOAL_EDGE, 10, font_name=FONT, anchor_y="bottom"))
        for zone, label in zip(zones, self.labels):
            if zone.kind == "goal":
                text = f"{zone.id or f'goal{goals}'}  {percent(zone.target or 0.0)}"
                goals += 1
            else:
                text = zone.id or "drain"
            if label.text != text:
                label.text = text
            x, y = camera.world_to_screen((zone.min[0], zone.max[1]))
            label.position = (x + 4, y + 3)
            label.draw()

    def _draw_bands(self) -> None:
        w, h = self.window.get_size()
        arcade.draw_lrbt_rectangle_filled(0, w, h - TOOLBAR_PX, h, BAND_BACK)
        arcade.draw_lrbt_rectangle_filled(w - PANEL_PX, w, STATUS_PX, h - TOOLBAR_PX, PANEL_BACK)
        arcade.draw_lrbt_rectangle_filled(0, w, 0, STATUS_PX, BAND_BACK)
        err = self.problem if self.gesture is None else self._problem
        problem_text = f"problem: {err}" if err is not None else "the level can be saved and played"
        pointer = f"x {self.pointer[0]:.3f}  y {self.pointer[1]:.3f} m   " if self.pointer is not None else ""
        grid = f"grid {GRID:g} m" if self.snapping else "grid off"
        self._set(self.status_info, f"{pointer}{grid}   zoom {100.0 * self.zoom:.0f}%", DIM)
        room = max(int((w - 300) / 6.2), 20)  # characters that fit left of the pointer's numbers
        self._set(self.status_problem, _fit(problem_text, room), RECORD if err is not None else GOOD)
        if self.message and time.monotonic() < self.message_until:
            self._set(self.status_message, _fit(self.message, int((w - 20) / 6.2)), self.message_color)
        else:
            hint = f"{TOOL_NAMES[self.tool]}: {HINTS[self.tool]}      {KEYS_HINT}"
            self._set(self.status_message, _fit(hint, int((w - 20) / 6.2)), DIM)
        name = str(self.save_path)
        room = int((PANEL_PX - 20) / 6.2)
        name = name if len(name) <= room else "\u2026" + name[-(room - 1):]
        self._set(self.status_file, name, WARN if self.dirty else DIM)
        self._set(self.status_dirty, "unsaved changes" if self.dirty else "saved" if self.clean else "", WARN
                  if self.dirty else DIM)
        self.status_problem.position = (10, 27)
        self.status_message.position = (10, 9)
        self.status_info.position = (w - 10, 27)
        self.status_file.position = (w - PANEL_PX + 10, STATUS_PX + 26)
        self.status_dirty.position = (w - PANEL_PX + 10, STATUS_PX + 10)
        for text in (self.status_problem, self.status_message, self.status_file, self.status_info, self.status_dirty):
            text.draw()

    @staticmethod
    def _set(text: arcade.Text, value: str, color=None) -> None:
        if text.text != value:
            text.text = value
        if color is not None and tuple(text.color) != tuple(color):
            text.color = color

    def _update_caption(self) -> None:
        caption = f"Splashbox editor - {self.save_path}{' *' if self.dirty else ''}"
        if caption != self._caption:
            self._caption = caption
            try:
                self.window.set_caption(caption)
            except Exception:  # a headless window may have no caption to set
                pass


class EditorPlayView(PlayView):
    """F5 in the editor: the level played with the game's play view; Esc goes back to the editor,
    which still holds the level exactly as it was."""

    HELP = ("Esc back to the editor   Space pause   N step   Backspace restart   F speed x2   V look   "
            "H help   mouse: drag a body")

    def __init__(self, editor: EditorView, level: Level):
        self.editor = editor
        super().__init__(editor.save_path, level=level, progress=None, window=editor.window)
        self.hud.help.text = self.HELP
        self._say("test play: Esc goes back to the editor", TEXT)

    def back_to_levels(self, message: str = "") -> None:
        self.window.show_view(self.editor)

    def _finish(self, won: bool) -> None:
        self.ended = True
        self.clock.paused = True
        if won:
            self._say(f"won at t = {self.sim.time:.2f} s: Esc back to the editor, Backspace again", GOOD)
        else:
            self._say("time is up: Esc back to the editor, Backspace again", WARN)

    def _toggle_recording(self) -> None:
        self._say("replays are recorded in `splashbox play` of the saved level", WARN)

    def on_close(self) -> bool:
        self.window.show_view(self.editor)
        return self.editor.on_close()
