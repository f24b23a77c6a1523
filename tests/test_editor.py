"""The level editor, headless, driven by synthetic mouse and key events: every tool places what
it should and a saved level loads back the same; undo restores exactly and redo replays; a
failed save keeps the old file and says why; a saved level runs with ``splashbox run``; the
autosave is offered back; F5 test-plays and Esc returns to the level as it was; Tiled import."""

from __future__ import annotations

import json
import math
import os
import random
import threading

os.environ["ARCADE_HEADLESS"] = "1"  # before arcade is imported: no display needed

import arcade  # noqa: E402
import pytest  # noqa: E402
from conftest import run_json  # noqa: E402

import game.app.editor as editor_module  # noqa: E402
import game.level  # noqa: E402
from game.app import editor_model as em  # noqa: E402
from game.app.editor import EditorPlayView, EditorView  # noqa: E402
from game.app.editor_model import Ref, open_for_editing  # noqa: E402
from game.app.loading import LoadingView  # noqa: E402
from game.app.preparation import Preparation  # noqa: E402
from game.cli import main  # noqa: E402
from game.level import BlockEmitter, Collider, Fluid, Level, StreamEmitter, World, Zone, load_level  # noqa: E402

WINDOW = (1200, 700)
LEFT = arcade.MOUSE_BUTTON_LEFT
K = arcade.key
SMALL = {"format": "splashbox.level/1", "name": "Small", "duration": 2.0, "world": {"size": [1.2, 0.6]},
         "fluid": {"spacing": 0.04}, "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [0.4, 0.2]}],
         "colliders": [{"kind": "box", "id": "crate", "center": [0.8, 0.1], "size": [0.1, 0.1], "body": "dynamic",
                        "density": 500.0}],
         "zones": [{"kind": "goal", "id": "cup", "min": [0.9, 0.0], "max": [1.2, 0.3], "target": 0.5}]}


@pytest.fixture(scope="module")
def window():
    win = arcade.Window(*WINDOW, "editor test", visible=False)
    yield win
    win.close()


class Exits:
    def __init__(self):
        self.count = 0

    def __call__(self):
        self.count += 1


@pytest.fixture
def open_editor(window):
    """Open the editor on a path; the editor's quitting is recorded instead of closing the window."""
    views = []

    def make(path, **kwargs):
        exits = Exits()
        view = EditorView(open_for_editing(path), window=window, on_exit=exits, **kwargs)
        view.exits = exits
        window.show_view(view)
        view.on_draw()
        views.append(view)
        return view

    yield make
    window.show_view(arcade.View(window))  # unhook the last editor's handlers


def send(window, *event):
    window.dispatch_event(*event)
    window.dispatch_events()


def screen(view, point):
    return [int(round(c)) for c in view.camera.world_to_screen(point)]


def key(view, symbol, modifiers=0):
    send(view.window, "on_key_press", symbol, modifiers)
    send(view.window, "on_key_release", symbol, modifiers)


def drag(view, a, b, modifiers=0, steps=3, draw=False):
    """Press at world point ``a``, move to ``b`` in a few steps, release there (``draw``: a frame
    after every step)."""
    w = view.window
    x0, y0 = screen(view, a)
    x1, y1 = screen(view, b)
    send(w, "on_mouse_press", x0, y0, LEFT, modifiers)
    px, py = x0, y0
    for k in range(1, steps + 1):
        x = round(x0 + (x1 - x0) * k / steps)
        y = round(y0 + (y1 - y0) * k / steps)
        send(w, "on_mouse_drag", x, y, x - px, y - py, LEFT, modifiers)
        px, py = x, y
        if draw:
            view.on_draw()
    send(w, "on_mouse_release", x1, y1, LEFT, modifiers)
    if draw:
        view.on_draw()


def drag_screen(view, a, b, modifiers=0):
    w = view.window
    send(w, "on_mouse_press", *a, LEFT, modifiers)
    send(w, "on_mouse_drag", *b, b[0] - a[0], b[1] - a[1], LEFT, modifiers)
    send(w, "on_mouse_release", *b, LEFT, modifiers)


def click(view, point, modifiers=0):
    x, y = screen(view, point)
    send(view.window, "on_mouse_press", x, y, LEFT, modifiers)
    send(view.window, "on_mouse_release", x, y, LEFT, modifiers)


def click_widget(view, widget):
    view.on_draw()  # the panel is laid out when it is drawn, as a user sees it before clicking
    x, y = widget.rect.center
    send(view.window, "on_mouse_press", round(x), round(y), LEFT, 0)
    send(view.window, "on_mouse_release", round(x), round(y), LEFT, 0)


def type_into(view, field_key, text):
    """Click a field of the properties panel, type ``text`` over its value, press Enter."""
    field = view.panel.inputs[field_key]
    click_widget(view, field)
    assert field.active
    send(view.window, "on_text", text)
    key(view, K.ENTER)


def write(path, data):
    path.write_text(json.dumps(data))
    return path


# -- placing and saving -------------------------------------------------------------------


def build_everything(view):
    """One of each kind of thing, placed with the tools."""
    key(view, K.L)
    drag(view, (0.5, 0.5), (2.0, 1.0))
    key(view, K.B)
    drag(view, (3.0, 2.0), (3.4, 2.3))
    key(view, K.TAB)  # the new box is selected: make it dynamic
    key(view, K.C)
    drag(view, (5.0, 3.0), (5.2, 3.0))
    key(view, K.TAB)
    key(view, K.TAB)  # static -> dynamic -> kinematic
    key(view, K.P)
    for p in ((6.0, 0.5), (7.0, 0.5), (7.0, 1.5), (6.5, 1.0), (6.0, 1.5)):  # concave, static
        click(view, p)
    key(view, K.ENTER)
    key(view, K.E)
    drag(view, (0.2, 2.0), (1.2, 3.0))
    key(view, K.W)
    drag(view, (1.5, 4.0), (2.0, 4.0))
    key(view, K.G)
    drag(view, (7.0, 3.0), (7.8, 4.0))
    key(view, K.D)
    drag(view, (4.0, 0.0), (4.5, 0.1))


def test_each_tool_places_its_thing_and_the_saved_level_loads_back_the_same(tmp_path, open_editor):
    path = tmp_path / "made.json"
    view = open_editor(path)
    assert view.level.world == World((8.0, 4.5), bounds="closed") and not view.dirty
    build_everything(view)
    level = view.level
    segment, box, circle, polygon = level.colliders
    assert segment == Collider("segment", a=(0.5, 0.5), b=(2.0, 1.0), radius=em.DEFAULT_SEGMENT_RADIUS)
    assert (box.kind, box.center, box.size, box.body, box.density) == ("box", (3.2, 2.15), (0.4, 0.3), "dynamic",
                                                                       em.DEFAULT_DENSITY)
    assert (circle.center, circle.radius, circle.body, circle.motion) == ((5.0, 3.0), 0.2, "kinematic",
                                                                          em.DEFAULT_MOTION)
    assert polygon.points == ((6.0, 0.5), (7.0, 0.5), (7.0, 1.5), (6.5, 1.0), (6.0, 1.5))
    block, stream = level.emitters
    assert block == BlockEmitter((0.2, 2.0), (1.2, 3.0))
    assert (stream.position, stream.direction, stream.speed) == ((1.5, 4.0), (1.0, 0.0), 2.0)
    assert level.zones == (Zone("goal", (7.0, 3.0), (7.8, 4.0), target=em.DEFAULT_TARGET),
                           Zone("drain", (4.0, 0.0), (4.5, 0.1)))
    assert view.dirty and view.problem is None
    key(view, K.S, K.MOD_CTRL)
    assert not view.dirty and "saved" in view.message
    assert load_level(path) == level
    # and the same file opened again is the same level, with nothing to save
    again = open_editor(path)
    assert again.level == level and not again.dirty


def test_shift_places_freely_and_the_grid_snaps_otherwise(tmp_path, open_editor):
    view = open_editor(tmp_path / "free.json")
    key(view, K.B)
    drag(view, (1.013, 1.027), (1.51, 1.33))
    assert view.level.colliders[0].center == (1.25, 1.2) and view.level.colliders[0].size == (0.5, 0.3)
    drag(view, (3.013, 1.027), (3.51, 1.33), modifiers=K.MOD_SHIFT)
    free = view.level.colliders[1]
    assert free.center != (3.25, 1.2) and free.size != (0.5, 0.3)
    assert free.center == pytest.approx((3.26, 1.18), abs=0.02)


def test_select_moves_resizes_and_rotates_with_the_handles(tmp_path, open_editor):
    view = open_editor(tmp_path / "handles.json")
    key(view, K.B)
    drag(view, (2.0, 2.0), (3.0, 2.5))  # centre (2.5, 2.25), size (1.0, 0.5)
    key(view, K.S)
    drag(view, (2.5, 2.25), (3.02, 1.73))  # move: the centre lands on the grid
    box = view.level.colliders[0]
    assert box.center == (3.0, 1.75) and box.size == (1.0, 0.5)
    drag(view, (3.5, 2.0), (4.0, 2.5))  # the top-right corner; the bottom-left one stays
    box = view.level.colliders[0]
    assert box.size == (1.5, 1.0) and box.center == (3.25, 2.0)
    rot = dict(em.handles(box, 1.0 / view.camera.scale))["rotate"]
    drag_screen(view, screen(view, rot), screen(view, (box.center[0] - 1.0, box.center[1] + 1.0)))
    assert view.level.colliders[0].angle == pytest.approx(math.radians(45.0))
    assert len(view.history.undo_stack) == 4  # add, move, resize, rotate: one step each
    # clicking empty space selects nothing; Delete then has nothing to remove
    click(view, (7.5, 4.2))
    assert view.selection is None
    key(view, K.DELETE)
    assert len(view.level.colliders) == 1
    click(view, (3.25, 2.0))
    key(view, K.DELETE)
    assert view.level.colliders == ()


def test_the_panel_edits_the_selection_and_the_level(tmp_path, open_editor):
    view = open_editor(tmp_path / "panel.json")
    key(view, K.B)
    drag(view, (1.0, 1.0), (1.4, 1.2))
    type_into(view, "id", "crate")
    type_into(view, "size.x", "0.25")
    click_widget(view, view.panel.buttons["body"])  # static -> dynamic, as Tab does
    type_into(view, "density", "300")
    box = view.level.colliders[0]
    assert (box.id, box.size, box.body, box.density) == ("crate", (0.25, 0.2), "dynamic", 300.0)
    key(view, K.TAB)
    key(view, K.TAB)  # kinematic, then static again: density gone
    assert view.level.colliders[0].body == "static" and view.level.colliders[0].density is None
    key(view, K.TAB)
    key(view, K.TAB)  # kinematic: its motion can be set
    type_into(view, "motion.period", "3.5")
    click_widget(view, view.panel.buttons["motion"])
    type_into(view, "motion.speed", "-2")
    assert view.level.colliders[0].motion == game.level.Rotate(speed=-2.0)
    type_into(view, "friction", "lots")  # not a number: nothing changes, the field says so
    assert view.level.colliders[0].friction == 0.5 and view.panel.inputs["friction"].invalid
    assert "not a number" in view.message
    key(view, K.ESCAPE)  # nothing selected: the level's own settings
    assert view.selection is None
    type_into(view, "world.size.x", "6")
    type_into(view, "world.gravity.y", "-5")
    click_widget(view, view.panel.buttons["world.bounds"])
    assert view.level.world == World((6.0, 4.5), (0.0, -5.0), "open")
    key(view, K.G)
    drag(view, (5.0, 0.0), (6.0, 1.0))
    type_into(view, "target", "0.8")
    assert view.level.zones[0].target == 0.8
    key(view, K.W)
    drag(view, (1.0, 3.0), (1.0, 2.5))
    type_into(view, "rate", "250")
    type_into(view, "stop", "4")
    stream = view.level.emitters[0]
    assert (stream.rate, stream.stop, stream.direction) == (250.0, 4.0, (0.0, -1.0))
    click_widget(view, view.panel.inputs["width"])  # Ctrl+S while typing saves what was typed
    send(view.window, "on_text", "0.2")
    key(view, K.S, K.MOD_CTRL)
    assert view.level.emitters[0].width == 0.2 and load_level(tmp_path / "panel.json") == view.level


def test_the_wheel_zooms_about_the_pointer_and_the_right_button_pans(tmp_path, open_editor):
    view = open_editor(tmp_path / "zoom.json")
    x, y = screen(view, (2.0, 1.0))
    send(view.window, "on_mouse_scroll", x, y, 0, 3)
    assert view.zoom == pytest.approx(1.2**3)
    assert view.camera.screen_to_world((x, y)) == pytest.approx((2.0, 1.0))
    right = arcade.MOUSE_BUTTON_RIGHT
    send(view.window, "on_mouse_press", x, y, right, 0)
    send(view.window, "on_mouse_drag", x + 100, y + 50, 100, 50, right, 0)
    send(view.window, "on_mouse_release", x + 100, y + 50, right, 0)
    assert view.camera.world_to_screen((2.0, 1.0)) == pytest.approx((x + 100, y + 50))
    key(view, K.B)  # the tools place where the pointer is, zoomed and panned
    drag(view, (1.9, 0.9), (2.1, 1.1))
    assert view.level.colliders[0].center == (2.0, 1.0) and view.level.colliders[0].size == (0.2, 0.2)
    key(view, K.HOME)
    assert view.zoom == 1.0 and view.pan == (0.0, 0.0)
    key(view, K.P)  # a click on the first point closes a polygon too
    for p in ((5.0, 1.0), (6.0, 1.0), (5.5, 2.0), (5.0, 1.0)):
        click(view, p)
    assert view.level.colliders[1].points == ((5.0, 1.0), (6.0, 1.0), (5.5, 2.0))


# -- undo and redo ------------------------------------------------------------------------


def random_edit(view, rng):
    """One random edit through the View's events."""
    w, h = view.level.world.size
    point = (round(rng.uniform(0.3, w - 0.3), 3), round(rng.uniform(0.3, h - 0.3), 3))
    other = (point[0] + rng.uniform(-0.8, 0.8), point[1] + rng.uniform(-0.8, 0.8))
    other = (min(max(other[0], 0.05), w - 0.05), min(max(other[1], 0.05), h - 0.05))
    action = rng.choice(["make", "make", "make", "move", "handle", "tab", "delete", "nudge", "field", "undo",
                         "duplicate"])
    shift = K.MOD_SHIFT if rng.random() < 0.3 else 0
    if action == "undo":
        key(view, K.Z, K.MOD_CTRL)
        return action
    if action == "make":
        symbol = rng.choice([K.L, K.B, K.C, K.E, K.W, K.G, K.D, K.P])
        key(view, symbol)
        if symbol == K.P:
            for p in (point, (point[0] + 0.3, point[1]), (point[0] + 0.15, point[1] + 0.3)):
                click(view, p, shift)
            key(view, K.ENTER)
        else:
            drag(view, point, other, shift)
        return action
    key(view, K.S)
    items = [(s, i, it) for s in em.SECTIONS for i, it in enumerate(getattr(view.level, s))]
    if not items:
        return action
    section, index, item = rng.choice(items)
    view.selection = Ref(section, index)
    view._sync_ui()
    if action == "move":
        start = em.anchor_of(item)
        drag(view, start, (start[0] + rng.uniform(-0.5, 0.5), start[1] + rng.uniform(-0.5, 0.5)), shift)
    elif action == "handle":
        name, spot = rng.choice(em.handles(item, 1.0 / view.camera.scale))
        drag_screen(view, screen(view, spot), screen(view, other), shift)
    elif action == "tab":
        key(view, K.TAB)
    elif action == "delete":
        key(view, K.DELETE)
    elif action == "nudge":
        key(view, rng.choice([K.LEFT, K.RIGHT, K.UP, K.DOWN]), shift)
    elif action == "duplicate":
        key(view, K.D, K.MOD_CTRL)
    elif action == "field" and view.panel.inputs:
        name = rng.choice(sorted(view.panel.inputs))
        if name != "id":
            type_into(view, name, f"{rng.uniform(0.05, 0.9):.3f}")
    return action


def test_undo_after_any_edits_restores_each_level_exactly_and_redo_replays_them(tmp_path, open_editor):
    view = open_editor(tmp_path / "history.json")
    rng = random.Random(20240611)
    states = [view.level]  # every level the editor showed after a change, kept by the test
    actions = []
    for _ in range(50):
        action = random_edit(view, rng)
        if action == "undo":  # an undo in the middle of the edits goes back one level
            if len(states) > 1:
                states.pop()
            assert view.level == states[-1]
        elif view.level != states[-1]:
            states.append(view.level)
            actions.append(action)
    assert len(states) >= 25 and {"make", "move", "handle", "delete", "field", "nudge"} <= set(actions)
    kinds = {type(i).__name__ for lv in states for s in em.SECTIONS for i in getattr(lv, s)}
    assert {"Collider", "BlockEmitter", "StreamEmitter", "Zone"} <= kinds
    final = view.level
    for expected in reversed(states[:-1]):
        key(view, K.Z, K.MOD_CTRL)
        assert view.level == expected
    assert view.level == em.new_level(tmp_path / "history.json") and not view.history.can_undo
    key(view, K.Z, K.MOD_CTRL)
    assert "nothing to undo" in view.message
    for expected in states[1:]:
        key(view, K.Y, K.MOD_CTRL)
        assert view.level == expected
    assert view.level == final and not view.history.can_redo


def test_each_change_is_one_undo_step_and_a_new_change_drops_the_redo(tmp_path, open_editor):
    view = open_editor(tmp_path / "steps.json")
    empty = view.level
    key(view, K.B)
    drag(view, (1.0, 1.0), (1.5, 1.5))
    one = view.level
    key(view, K.S)
    drag(view, (1.25, 1.25), (2.0, 2.0))  # a whole drag is one step
    two = view.level
    assert len(view.history.undo_stack) == 2
    key(view, K.Z, K.MOD_CTRL)
    assert view.level == one
    key(view, K.Z, K.MOD_CTRL | K.MOD_SHIFT)  # Ctrl+Shift+Z redoes too
    assert view.level == two
    key(view, K.Z, K.MOD_CTRL)
    key(view, K.Z, K.MOD_CTRL)
    assert view.level == empty
    key(view, K.C)
    drag(view, (4.0, 2.0), (4.3, 2.0))
    assert not view.history.can_redo
    click_widget(view, view.toolbar.command_buttons["undo"])
    assert view.level == empty


# -- saving -------------------------------------------------------------------------------


def test_a_failed_write_keeps_the_old_file_and_tells_the_user(tmp_path, open_editor, monkeypatch):
    path = write(tmp_path / "kept.json", SMALL)
    before = path.read_bytes()
    view = open_editor(path)
    key(view, K.B)
    drag(view, (0.1, 0.4), (0.3, 0.5))

    def read_only(*_args):
        raise OSError(30, "Read-only file system")

    monkeypatch.setattr(game.level.os, "replace", read_only)
    key(view, K.S, K.MOD_CTRL)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")] == []
    view.on_draw()
    shown = view.status_message.text
    assert shown.startswith("not saved: ") and "Read-only file system" in shown and str(path) in shown
    assert view.dirty
    key(view, K.S, K.MOD_CTRL)  # once writing works again the same level is saved
    assert load_level(path) == view.level and not view.dirty


def test_a_save_into_a_folder_that_is_a_file_fails_and_says_why(tmp_path, open_editor):
    folder = tmp_path / "sub"
    folder.mkdir()
    view = open_editor(folder / "new.json")
    key(view, K.B)
    drag(view, (1.0, 1.0), (1.5, 1.5))
    folder.rmdir()
    folder.write_text("not a folder")
    assert not view.save()
    view.on_draw()
    assert "not saved" in view.status_message.text and "Not a directory" in view.status_message.text
    assert folder.read_text() == "not a folder"


def test_a_level_that_would_not_load_is_not_saved_and_the_editor_says_why(tmp_path, open_editor):
    path = write(tmp_path / "valid.json", SMALL)
    before = path.read_bytes()
    view = open_editor(path)
    click(view, (0.8, 0.1))  # the crate
    assert view.selection == Ref("colliders", 0)
    type_into(view, "size.x", "-0.1")
    view.on_draw()
    assert "colliders[0].size" in view.status_problem.text
    key(view, K.S, K.MOD_CTRL)
    assert path.read_bytes() == before
    view.on_draw()
    assert view.status_message.text.startswith("not saved: ") and "colliders[0].size[0]" in view.message
    key(view, K.F5)  # nor played
    assert view.window.current_view is view and view.message.startswith("cannot play: ")
    key(view, K.Z, K.MOD_CTRL)
    assert view.problem is None and not view.dirty


def test_a_saved_level_runs_with_splashbox_run_and_matches_the_editor(tmp_path, open_editor):
    path = tmp_path / "runs.json"
    view = open_editor(path)
    type_into(view, "world.size.x", "2")
    type_into(view, "world.size.y", "1")
    type_into(view, "fluid.spacing", "0.05")
    key(view, K.L)
    drag(view, (0.6, 0.0), (1.0, 0.3))
    key(view, K.B)
    drag(view, (1.3, 0.5), (1.5, 0.7))
    key(view, K.TAB)
    type_into(view, "id", "crate")
    key(view, K.E)
    drag(view, (0.0, 0.0), (0.5, 0.5))
    key(view, K.W)
    drag(view, (0.2, 0.8), (0.45, 0.8))
    key(view, K.G)
    drag(view, (1.5, 0.0), (2.0, 0.5))
    type_into(view, "id", "basin")
    key(view, K.D)
    drag(view, (1.9, 0.9), (2.0, 1.0))
    key(view, K.S, K.MOD_CTRL)
    assert not view.dirty
    level = view.level
    summary = run_json(path, "--seconds", "0.02")  # a few steps: the bodies are where they were put
    assert summary["goals"] == [{"id": "basin", "fraction": summary["goals"][0]["fraction"], "target": 0.5,
                                 "met": summary["goals"][0]["met"]}]
    assert [b["id"] for b in summary["bodies"]] == level.body_ids() == ["crate"]
    assert summary["bodies"][0]["position"] == pytest.approx(level.colliders[1].center, abs=0.01)
    block = game.level.block_lattice(level.emitters[0], 0.05)
    streamed = game.level.stream_count(level.emitters[1], 0.02)
    assert block[0] * block[1] <= summary["emitted"] <= block[0] * block[1] + streamed
    assert summary["nan"] == 0
    assert load_level(path) == level


# -- quitting and the autosave --------------------------------------------------------------


def test_quitting_with_unsaved_changes_asks_first(tmp_path, open_editor):
    path = write(tmp_path / "ask.json", SMALL)
    view = open_editor(path)
    assert view.on_close() is True and view.exits.count == 1  # nothing changed: it just quits
    view = open_editor(path)
    key(view, K.B)
    drag(view, (0.1, 0.4), (0.3, 0.5))
    send(view.window, "on_close")
    assert view.dialog_kind == "quit" and view.exits.count == 0
    key(view, K.ESCAPE)  # keep editing
    assert view.dialog is None and view.exits.count == 0 and view.dirty
    view.request_quit()  # the dialog's buttons answer it too
    cancel = next(w for w in view.ui.walk_widgets(layer=None) if getattr(w, "text", None) == "Cancel")
    click_widget(view, cancel)
    assert view.dialog is None and view.exits.count == 0
    key(view, K.Q, K.MOD_CTRL)
    assert view.dialog_kind == "quit"
    key(view, K.S)  # save, then quit
    assert view.exits.count == 1 and load_level(path) == view.level
    view = open_editor(path)
    key(view, K.DELETE)
    click(view, (0.8, 0.1))
    key(view, K.DELETE)
    view.request_quit()
    key(view, K.D)  # discard
    assert view.exits.count == 1 and len(load_level(path).colliders) == 2


def test_the_autosave_is_written_after_changes_and_offered_back_after_a_crash(tmp_path, open_editor):
    path = write(tmp_path / "crash.json", SMALL)
    autosave = tmp_path / ".crash.autosave.json"
    view = open_editor(path, autosave_seconds=1.0)
    view.on_update(2.0)
    assert not autosave.exists()  # nothing changed, nothing to keep
    key(view, K.B)
    drag(view, (0.1, 0.4), (0.3, 0.5))
    changed = view.level
    send(view.window, "on_update", 0.6)
    assert not autosave.exists()
    send(view.window, "on_update", 0.6)
    assert autosave.exists() and em.read_autosave(autosave) == changed
    assert load_level(path) != changed  # the level file itself is untouched
    # the editor dies here without quitting; opening the level again offers the changes back
    again = open_editor(path)
    assert again.dialog_kind == "restore" and again.level == load_level(path)
    key(again, K.R)
    assert again.dialog is None and again.level == changed and again.dirty
    key(again, K.Z, K.MOD_CTRL)  # the restore is one undo step
    assert again.level == load_level(path)
    key(again, K.Y, K.MOD_CTRL)
    key(again, K.S, K.MOD_CTRL)
    assert load_level(path) == changed and not autosave.exists()


def test_a_discarded_or_cleanly_quit_autosave_is_removed(tmp_path, open_editor):
    path = write(tmp_path / "gone.json", SMALL)
    autosave = em.autosave_path(path)
    view = open_editor(path, autosave_seconds=0.5)
    key(view, K.B)
    drag(view, (0.1, 0.4), (0.3, 0.5))
    view.on_update(1.0)
    assert autosave.exists()
    key(view, K.Z, K.MOD_CTRL)  # back to what is saved: no unsaved changes to keep
    view.on_update(0.1)
    assert not autosave.exists()
    key(view, K.Y, K.MOD_CTRL)
    view.on_update(1.0)
    assert autosave.exists()
    view.request_quit()
    key(view, K.D)
    assert not autosave.exists() and view.exits.count == 1
    view = open_editor(path, autosave_seconds=0.5)  # a crash again, and then the offer is declined
    key(view, K.B)
    drag(view, (0.1, 0.4), (0.3, 0.5))
    view.on_update(1.0)
    again = open_editor(path)
    assert again.dialog_kind == "restore"
    key(again, K.D)
    assert not autosave.exists() and again.level == load_level(path)


# -- test play --------------------------------------------------------------------------------


def test_f5_plays_the_level_in_place_and_esc_returns_to_it_unchanged(tmp_path, open_editor):
    path = write(tmp_path / "play.json", SMALL)
    view = open_editor(path)
    key(view, K.B)
    drag(view, (0.5, 0.4), (0.7, 0.45))  # an unsaved change is played too
    level, undo, redo = view.level, list(view.history.undo_stack), list(view.history.redo_stack)
    key(view, K.F5)
    play = view.window.current_view
    assert isinstance(play, EditorPlayView) and play.level is level
    for _ in range(6):
        send(view.window, "on_update", 1.0 / 60.0)
    play.on_draw()
    assert play.sim.step_count > 0 and play.sim.particles.count > 0
    assert len(play.sim.world.static_shapes) == 1 + 4  # the new box and the closed world's walls
    x, y = [int(v) for v in play.camera.world_to_screen((0.8, 0.1))]
    send(view.window, "on_mouse_press", x, y, LEFT, 0)  # the game's own input works in the test play
    assert play.holding
    send(view.window, "on_mouse_release", x, y, LEFT, 0)
    key(view, K.ESCAPE)
    assert view.window.current_view is view
    assert view.level is level and view.history.undo_stack == undo and view.history.redo_stack == redo
    view.on_draw()
    key(view, K.B)  # and editing goes on: the editor has its keys and mouse back
    drag(view, (0.1, 0.4), (0.3, 0.5))
    assert len(view.level.colliders) == 3


def test_f5_while_the_kernels_compile_waits_for_them_and_esc_goes_back(tmp_path, open_editor):
    gate = threading.Event()

    def compiling(solvers, notice):
        notice("compiling the simulation kernels...")
        assert gate.wait(30)

    preparation = Preparation(warm=compiling)
    path = write(tmp_path / "play.json", SMALL)
    view = open_editor(path, preparation=preparation)
    key(view, K.B)
    drag(view, (0.5, 0.4), (0.7, 0.45))  # the editor works while the kernels compile
    assert len(view.level.colliders) == 2
    key(view, K.F5)
    waiting = view.window.current_view
    assert isinstance(waiting, LoadingView) and "compiling" in waiting.status()
    key(view, K.ESCAPE)  # back to the editor: the compile goes on
    assert view.window.current_view is view
    key(view, K.F5)
    waiting = view.window.current_view
    for _ in range(3):
        send(view.window, "on_update", 1.0 / 60.0)
    waiting.on_draw()
    assert view.window.current_view is waiting
    gate.set()
    assert preparation.wait(30)
    send(view.window, "on_update", 1.0 / 60.0)
    play = view.window.current_view
    assert isinstance(play, EditorPlayView) and play.level is view.level
    key(view, K.ESCAPE)
    assert view.window.current_view is view
    key(view, K.F5)  # once the kernels are ready, F5 plays at once
    assert isinstance(view.window.current_view, EditorPlayView)
    key(view, K.ESCAPE)


# -- many colliders -------------------------------------------------------------------------


def test_hundreds_of_colliders_are_drawn_from_one_cached_buffer(tmp_path, open_editor, monkeypatch):
    colliders = []
    for k in range(400):
        x, y = 0.2 + (k % 40) * 0.19, 0.3 + (k // 40) * 0.4
        kind = ("box", "circle", "segment", "polygon")[k % 4]
        if kind == "box":
            colliders.append({"kind": "box", "center": [x, y], "size": [0.1, 0.1]})
        elif kind == "circle":
            colliders.append({"kind": "circle", "center": [x, y], "radius": 0.05})
        elif kind == "segment":
            colliders.append({"kind": "segment", "a": [x - 0.05, y], "b": [x + 0.05, y + 0.05]})
        else:
            colliders.append({"kind": "polygon", "points": [[x - 0.05, y], [x + 0.05, y], [x, y + 0.08]]})
    path = write(tmp_path / "many.json", {"format": "splashbox.level/1", "world": {"size": [8.0, 4.5]},
                                          "colliders": colliders})
    view = open_editor(path)
    builds = view.static_builds
    made = []

    original = editor_module.item_triangles

    def counting(item, px):
        made.append(item)
        return original(item, px)

    monkeypatch.setattr(editor_module, "item_triangles", counting)
    for _ in range(5):
        view.on_draw()
    assert view.static_builds == builds and made == []  # nothing is made again while nothing changes
    assert view.static.count > 400 * 6
    target = view.level.colliders[0]
    key(view, K.S)
    drag(view, target.center, (target.center[0] + 0.05, target.center[1] + 0.4), steps=6, draw=True)
    assert view.level.colliders[0].center == (target.center[0] + 0.05, target.center[1] + 0.4)
    # only the dragged box was turned into triangles again (each frame while it was dragged, once
    # when it was put down), none of the other 399
    others = {id(c) for c in view.level.colliders[1:]}
    assert 1 <= len(made) <= 8 and not any(id(i) in others for i in made)
    assert view.static_builds - builds <= 2


# -- Tiled import -------------------------------------------------------------------------------

TMX = """<?xml version="1.0" encoding="UTF-8"?>
<map version="1.10" tiledversion="1.10.2" orientation="orthogonal" renderorder="right-down" width="20" height="10"
     tilewidth="20" tileheight="20" infinite="0" nextlayerid="4" nextobjectid="20">
 <properties>
  <property name="name" value="From Tiled"/>
  <property name="pixels_per_metre" type="float" value="100"/>
  <property name="duration" type="float" value="6"/>
 </properties>
 <layer id="3" name="tiles" width="20" height="10"><data encoding="csv">{tiles}</data></layer>
 <objectgroup id="1" name="solids">
  <object id="1" name="floor" x="0" y="180" width="200" height="20"/>
  <object id="2" name="crate" x="250" y="50" width="40" height="20" rotation="90">
   <properties><property name="body" value="dynamic"/><property name="density" type="float" value="400"/></properties>
  </object>
  <object id="3" x="300" y="100" width="40" height="40"><ellipse/></object>
  <object id="4" x="100" y="150"><polygon points="0,0 60,0 30,-40"/></object>
  <object id="5" x="220" y="120"><polyline points="0,0 50,50 100,50"/></object>
  <object id="6" name="paddle" x="50" y="20" width="60" height="10">
   <properties><property name="body" value="kinematic"/><property name="motion" value="rotate"/>
    <property name="speed" type="float" value="2"/></properties>
  </object>
  <object id="7" type="sign" x="10" y="10" width="10" height="10"/>
 </objectgroup>
 <objectgroup id="2" name="logic">
  <object id="10" name="cup" type="goal" x="340" y="140" width="60" height="60">
   <properties><property name="target" type="float" value="0.3"/></properties>
  </object>
  <object id="11" type="drain" x="0" y="195" width="20" height="5"/>
  <object id="12" type="block" x="0" y="100" width="80" height="60"/>
  <object id="13" type="stream" x="20" y="30"><polyline points="0,0 10,10"/></object>
 </objectgroup>
</map>
"""


def test_a_tiled_map_imports_to_the_expected_colliders_and_saves_as_a_level(tmp_path, open_editor):
    path = tmp_path / "map.tmx"
    path.write_text(TMX.format(tiles=",".join(["0"] * 200)))
    opened = open_for_editing(path)
    level = opened.level
    assert opened.imported and opened.save_path == tmp_path / "map.json"
    assert level.name == "From Tiled" and level.duration == 6.0 and level.world.size == (4.0, 2.0)
    floor, crate, ball, tri, seg1, seg2, paddle = level.colliders
    assert floor == Collider("box", id="floor", center=(1.0, 0.1), size=(2.0, 0.2))
    # rotated 90 degrees clockwise on the map about its top-left corner: counter-clockwise -90 in the level
    assert (crate.kind, crate.id, crate.body, crate.density) == ("box", "crate", "dynamic", 400.0)
    assert crate.size == (0.4, 0.2) and crate.angle == pytest.approx(-math.pi / 2)
    assert crate.center == pytest.approx((2.4, 1.3))
    assert ball == Collider("circle", center=(3.2, 0.8), radius=0.2)
    assert tri == Collider("polygon", points=((1.0, 0.5), (1.6, 0.5), (1.3, 0.9)))
    assert (seg1.kind, seg1.a, seg1.b) == ("segment", (2.2, 0.8), (2.7, 0.3))
    assert (seg2.a, seg2.b) == ((2.7, 0.3), (3.2, 0.3))
    assert (paddle.body, paddle.motion, paddle.id) == ("kinematic", game.level.Rotate(2.0), "paddle")
    assert level.zones == (Zone("goal", (3.4, 0.0), (4.0, 0.6), id="cup", target=0.3),
                           Zone("drain", (0.0, 0.0), (0.2, 0.05)))
    block, stream = level.emitters
    assert block == BlockEmitter((0.0, 0.4), (0.8, 1.0))
    assert isinstance(stream, StreamEmitter) and stream.position == (0.2, 1.7)
    assert stream.direction == pytest.approx((math.sqrt(0.5), -math.sqrt(0.5)), abs=1e-6)
    assert any("tiles" in n for n in opened.notes) and any("'sign'" in n for n in opened.notes)
    view = open_editor(path)
    assert view.dirty and "imported" in view.message and view.problem is None
    key(view, K.S, K.MOD_CTRL)
    assert load_level(tmp_path / "map.json") == level and path.read_text().startswith("<?xml")


def test_a_tiled_json_map_is_imported_and_never_overwritten(tmp_path):
    data = {"type": "map", "version": "1.10", "tiledversion": "1.10.2", "orientation": "orthogonal",
            "renderorder": "right-down", "width": 10, "height": 5, "tilewidth": 20, "tileheight": 20,
            "infinite": False, "nextlayerid": 2, "nextobjectid": 3, "tilesets": [],
            "layers": [{"type": "objectgroup", "id": 1, "name": "objects", "visible": True, "opacity": 1,
                        "x": 0, "y": 0, "draworder": "topdown", "objects": [
                            {"id": 1, "name": "", "type": "", "x": 0, "y": 80, "width": 200, "height": 20,
                             "rotation": 0, "visible": True},
                            {"id": 2, "name": "g", "type": "goal", "x": 150, "y": 0, "width": 50, "height": 40,
                             "rotation": 0, "visible": True}]}]}
    path = write(tmp_path / "map.json", data)
    opened = open_for_editing(path)
    assert opened.imported and opened.save_path == tmp_path / "map.level.json"
    assert opened.level.colliders == (Collider("box", center=(1.0, 0.1), size=(2.0, 0.2)),)
    assert opened.level.zones == (Zone("goal", (1.5, 0.6), (2.0, 1.0), id="g", target=0.5),)


# -- the command line and the model -------------------------------------------------------------


def test_edit_refuses_bad_input_with_one_line(tmp_path, write_level, capsys):
    bad = write_level({"world": {"size": [1, 1]}, "colliders": [{"kind": "circle", "center": [0.5, 0.5],
                                                                  "radius": -1}]}, "bad.json")
    cases = [
        ([str(bad)], "colliders[0].radius"),
        ([str(tmp_path / "missing.tmx")], "no such file"),
        ([str(tmp_path / "new-level.txt")], "must end in .json"),
        ([str(tmp_path / "no" / "such" / "folder.json")], "no such folder"),
    ]
    for argv, words in cases:
        assert main(["edit", *argv]) == 2, argv
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and words in lines[0], lines
    assert main(["edit", str(tmp_path / "fine.json")]) == 1  # headless: there is no window to edit in
    assert "needs a window" in capsys.readouterr().err
    assert not (tmp_path / "fine.json").exists()


def test_a_new_level_is_a_closed_8_by_4_5_world_and_unsaved_until_changed(tmp_path):
    opened = open_for_editing(tmp_path / "my_first-level.json")
    assert opened.level == Level(World((8.0, 4.5), (0.0, -9.81), "closed"), fluid=Fluid(solver="pbf"),
                                 name="My first level")
    assert opened.saved is None and not opened.imported
    assert em.default_new_path(tmp_path) == tmp_path / "untitled.json"
    (tmp_path / "untitled.json").write_text("{}")
    assert em.default_new_path(tmp_path) == tmp_path / "untitled-2.json"


def test_picking_prefers_the_smallest_item_and_handles_keep_the_opposite_corner():
    level = Level(World((4.0, 3.0)), colliders=(Collider("box", center=(1.0, 1.0), size=(0.2, 0.2)),),
                  zones=(Zone("goal", (0.0, 0.0), (2.0, 2.0), target=0.5),))
    assert em.pick(level, (1.05, 1.05), 0.01) == Ref("colliders", 0)
    assert em.pick(level, (1.5, 1.5), 0.01) == Ref("zones", 0)
    assert em.pick(level, (3.0, 2.5), 0.01) is None
    box = Collider("box", center=(0.0, 0.0), size=(2.0, 1.0), angle=math.pi / 2)
    bigger = em.drag_handle(box, "corner2", (-0.5, 1.0), (-1.0, 2.0), snapping=False)
    before, after = em.box_corners(box)[0], em.box_corners(bigger)[0]
    assert after == pytest.approx(before) and bigger.size == pytest.approx((3.0, 1.5))
    zone = Zone("drain", (0.0, 0.0), (1.0, 1.0))
    assert em.drag_handle(zone, "corner0", (0.0, 0.0), (1.5, 1.2), snapping=True) == Zone(
        "drain", (1.0, 1.0), (1.5, 1.2))
    segment = Collider("segment", a=(0.0, 0.0), b=(1.0, 0.0))
    assert em.next_body(segment) is None
    kinematic = em.with_body(em.with_body(Collider("circle", center=(1, 1), radius=0.1), "dynamic"), "kinematic")
    assert (kinematic.density, kinematic.motion) == (None, em.DEFAULT_MOTION)


def test_the_editor_modules_docstring_examples_hold():
    import doctest

    import game.app.editor_model
    import game.app.editor_shapes

    for module in (game.app.editor_model, game.app.editor_shapes):
        failed, attempted = doctest.testmod(module)
        assert attempted > 0 and failed == 0, module.__name__
