"""The game's Views, headless: each opens and draws; the mouse drags bodies through the
Simulation's grab/move/release; the fixed-step clock makes the frame rate irrelevant; the keys,
recording, results, replays and the play/edit command lines."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from pathlib import Path

os.environ["ARCADE_HEADLESS"] = "1"  # before arcade is imported: no display needed

import arcade  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from conftest import run_cli  # noqa: E402

from game.app.campaign import Progress, campaign_paths  # noqa: E402
from game.app.clock import StepClock  # noqa: E402
from game.app.loading import DRAW_SECONDS, SOFTWARE_DRAW_SECONDS, LoadingView, software_rendered  # noqa: E402
from game.app.play_view import WIN_LINGER_SECONDS, PlayView  # noqa: E402
from game.app.preparation import Preparation, pending, solver_order  # noqa: E402
from game.app.result_view import ResultView  # noqa: E402
from game.app.select_view import ROW_FILL, ROW_SELECTED, LevelSelectView  # noqa: E402
from game.cli import main  # noqa: E402
from game.level import load_level  # noqa: E402
from game.replay import SETTLE_LIMIT_SECONDS, GoalWatch, Recorder, load_replay, simulate  # noqa: E402
from game.sim import Simulation  # noqa: E402

WINDOW = (640, 400)
CRATE = {"kind": "box", "center": [0.3, 0.06], "size": [0.12, 0.12], "body": "dynamic", "density": 500.0,
         "id": "crate"}
POOL = {
    "name": "Pool",
    "world": {"size": [1.2, 0.6]},
    "fluid": {"spacing": 0.04},
    "duration": 5.0,
    "emitters": [{"kind": "block", "min": [0.6, 0.0], "max": [1.0, 0.2]}],
    "colliders": [CRATE],
    "zones": [{"kind": "goal", "id": "cup", "min": [0.0, 0.3], "max": [0.2, 0.6], "target": 0.5}],
}
WON_AT_ONCE = {**POOL, "name": "Already full",
               "zones": [{"kind": "goal", "id": "all", "min": [0.0, 0.0], "max": [1.2, 0.6], "target": 0.5}]}


@pytest.fixture(scope="module")
def window():
    win = arcade.Window(*WINDOW, "test", visible=False)
    yield win
    win.close()


@pytest.fixture
def progress(tmp_path):
    return Progress(tmp_path / "data" / "progress.json")


def send(window, *event):
    """Deliver an event the way the window's loop does: queued, then dispatched to the View."""
    window.dispatch_event(*event)
    window.dispatch_events()


def frames(view, count, dt=1.0 / 60.0):
    for _ in range(count):
        send(view.window, "on_update", dt)
    view.on_draw()


def screen(view, world_point):
    return [int(round(v)) for v in view.camera.world_to_screen(world_point)]


def pixel(view, x, y):
    return np.array(arcade.get_image(x, y, 1, 1).convert("RGB").getpixel((0, 0)))


# -- the clock ----------------------------------------------------------------------------


def test_the_clock_caps_a_late_frame_and_drops_its_backlog():
    clock = StepClock(dt=1 / 120)
    assert clock.advance(1 / 60) == 2 and not clock.behind
    assert clock.advance(0.2) == clock.max_steps and clock.behind  # 24 steps owed, 8 taken
    assert clock.advance(1 / 60) == 2 and not clock.behind  # the backlog is gone, not paid back
    clock.speed = 2.0
    assert clock.advance(1 / 60) == 4


def test_frames_at_30_or_144_hz_give_the_same_state(window, write_level):
    level = write_level(POOL)
    results = []
    for hz in (30, 144):
        view = PlayView(level, window=window, step_budget=None)
        window.show_view(view)
        for _ in range(hz // 2):  # half a second of frames
            view.on_update(1.0 / hz)
        results.append((view.sim.step_count, view.sim.state_hash()))
    assert results[0][0] == 60
    assert results[0] == results[1]


# -- the views open and draw --------------------------------------------------------------


def test_the_level_list_shows_the_campaign_and_opens_a_level(window, tmp_path, write_level, progress):
    first = write_level(POOL, "01-pool.json")
    write_level(WON_AT_ONCE, "02-full.json")
    write_level({**POOL, "colliders": [{"kind": "circle", "center": [0.5, 0.5], "radius": -1}]}, "03-broken.json")
    paths = campaign_paths(tmp_path)
    assert [p.name for p in paths] == ["01-pool.json", "02-full.json", "03-broken.json"]
    progress.record(first, won=True, goals=[{"id": "cup", "fraction": 0.6, "target": 0.5}], seconds=6.25)
    view = LevelSelectView(paths, Progress(progress.path), window=window)
    window.show_view(view)
    view.on_draw()
    assert view.rows[0][2].text == "won in 6.2 s" and view.rows[1][2].text == "not played"
    assert "colliders[0].radius" in view.entries[2].error

    def row_colour(k):
        left, right, bottom, top = view.row_rect(k)
        return pixel(view, int((left + right) / 2), int(bottom) + 3)

    assert np.abs(row_colour(0) - ROW_SELECTED[:3]).sum() < 6
    assert np.abs(row_colour(1) - ROW_FILL[:3]).sum() < 6
    send(window, "on_key_press", arcade.key.DOWN, 0)
    send(window, "on_key_press", arcade.key.DOWN, 0)
    view.on_draw()
    assert view.selected == 2 and np.abs(row_colour(2) - ROW_SELECTED[:3]).sum() < 6
    send(window, "on_key_press", arcade.key.ENTER, 0)  # a broken level does not open
    assert window.current_view is view and "radius" in view.message.text
    left, right, bottom, top = view.row_rect(1)
    send(window, "on_mouse_press", int(left + 20), int(top - 10), arcade.MOUSE_BUTTON_LEFT, 0)
    assert isinstance(window.current_view, PlayView) and window.current_view.level_path == paths[1]
    frames(window.current_view, 2)


def test_the_play_view_draws_the_water_and_the_hud(window, write_level):
    view = PlayView(write_level(POOL), window=window)
    window.show_view(view)
    frames(view, 3)
    assert view.sim.step_count > 0
    water = view.sim.particles.position[: view.sim.particles.count].mean(axis=0)
    r, g, b = pixel(view, *screen(view, water))
    assert b > r + 60, (r, g, b)
    assert "Pool" in view.hud.title.text and "cup" in view.hud.goals.text
    assert f"{view.sim.particles.count} particles" in view.hud.stats.text
    r, g, b = pixel(view, 5, WINDOW[1] - 5)  # the HUD band over the top of the window
    assert max(r, g, b) < 40


def test_keys_pause_step_restart_speed_and_look(window, write_level):
    view = PlayView(write_level(POOL), window=window, step_budget=None)
    window.show_view(view)
    press = lambda key: send(window, "on_key_press", key, 0)  # noqa: E731
    frames(view, 2)
    assert view.sim.step_count == 4  # two steps of 1/120 s per frame of 1/60 s
    press(arcade.key.SPACE)
    frames(view, 3)
    assert view.sim.step_count == 4 and "PAUSED" in view.hud.state.text
    press(arcade.key.N)
    frames(view, 2)
    assert view.sim.step_count == 5
    press(arcade.key.SPACE)
    press(arcade.key.F)
    frames(view, 1)
    assert view.sim.step_count == 9 and "x2" in view.hud.state.text
    press(arcade.key.BACKSPACE)
    assert view.sim.step_count == 0
    press(arcade.key.V)
    frames(view, 1)
    assert view.look == "circles"
    water = view.sim.particles.position[: view.sim.particles.count]
    r, g, b = pixel(view, *screen(view, water[0]))  # a circle is brightest at its centre
    assert b > r + 40, (r, g, b)
    press(arcade.key.V)
    assert view.look == "liquid"


# -- the mouse ----------------------------------------------------------------------------


def crate_x_after_frames(window, level, drag: bool) -> tuple[float, PlayView]:
    view = PlayView(level, window=window, step_budget=None)
    window.show_view(view)
    frames(view, 2)
    start = view.sim.world.by_id["crate"].body.position
    x, y = screen(view, start)
    held = []
    if drag:
        send(window, "on_mouse_press", x, y, arcade.MOUSE_BUTTON_LEFT, 0)
    for k in range(1, 31):
        if drag:
            tx, ty = screen(view, (start.x + 0.01 * k, start.y + 0.05))
            send(window, "on_mouse_drag", tx, ty, 0, 0, arcade.MOUSE_BUTTON_LEFT, 0)
        view.on_update(1.0 / 60.0)
        held.append(view.sim.world.held)
    if drag:
        view.on_draw()  # the grip is drawn: the frame must not fail with a body held
        send(window, "on_mouse_release", tx, ty, arcade.MOUSE_BUTTON_LEFT, 0)
    frames(view, 2)
    assert view.sim.world.held is None
    if drag:
        assert all(h is not None and h.id == "crate" for h in held)
    return view.sim.world.by_id["crate"].body.position.x, view


def test_dragging_with_the_mouse_moves_the_grabbed_body(window, write_level):
    level = write_level(POOL)
    x_free, _ = crate_x_after_frames(window, level, drag=False)
    x_dragged, view = crate_x_after_frames(window, level, drag=True)
    # the pointer went 0.3 m to the right; the crate followed most of the way
    assert x_dragged - x_free > 0.2, (x_free, x_dragged)


def test_a_press_on_empty_water_grabs_nothing(window, write_level):
    view = PlayView(write_level(POOL), window=window)
    window.show_view(view)
    x, y = screen(view, (0.9, 0.5))
    send(window, "on_mouse_press", x, y, arcade.MOUSE_BUTTON_LEFT, 0)
    frames(view, 2)
    assert view.sim.world.held is None and view.sim.missed_grabs


# -- results, progress, recording and replays ---------------------------------------------


def test_a_won_level_records_its_replay_and_best_result_then_shows_the_result(window, write_level, tmp_path,
                                                                             progress):
    level = write_level(WON_AT_ONCE, "01-full.json")
    other = write_level(POOL, "02-pool.json")
    view = PlayView(level, window=window, campaign=[level, other], progress=progress)
    window.show_view(view)
    send(window, "on_key_press", arcade.key.R, 0)
    assert view.recorder is not None and "REC" in view._state()[0]
    frames(view, 1)
    # won at once, while the water still moves: the recording goes on until it settles
    assert view.sim.won and view.saved_replay is None and "settles" in view.message
    send(window, "on_key_press", arcade.key.SPACE, 0)  # paused, the win still leads on, saved as it stands
    view.on_update(WIN_LINGER_SECONDS + 0.1)
    assert view.saved_replay == str(tmp_path / "replays" / "01-full-1.json")
    result = window.current_view
    assert isinstance(result, ResultView) and result.won and result.next_path == other
    result.on_draw()
    assert result.title.text == "Level complete!"
    stored = json.loads(progress.path.read_text())["levels"]["01-full"]
    assert stored["won"] and stored["score"] == 1.0
    replay = load_replay(view.saved_replay)
    assert replay.expect["won"] and simulate(replay, load_level(level)).won
    send(window, "on_key_press", arcade.key.ENTER, 0)
    assert isinstance(window.current_view, PlayView) and window.current_view.level_path == other


def test_a_won_recording_is_saved_once_its_goals_have_settled(window, write_level, tmp_path, progress):
    level = write_level(WON_AT_ONCE, "01-full.json")
    view = PlayView(level, window=window, progress=progress)
    window.show_view(view)
    send(window, "on_key_press", arcade.key.R, 0)
    frames(view, 1)
    won_step = view.sim.won_step
    assert view.sim.won and view.saved_replay is None
    for _ in range(int(SETTLE_LIMIT_SECONDS * 60) + 10):
        if view.saved_replay is not None:
            break
        frames(view, 1)
    assert view.saved_replay is not None and isinstance(window.current_view, PlayView)  # the result waited
    replay = load_replay(view.saved_replay)
    assert replay.steps >= won_step + GoalWatch(replay.dt).window  # at least half a second on
    # played again from its inputs, its goals had held still for the last half second
    watch = GoalWatch(replay.dt)
    sim = simulate(replay, load_level(level), on_step=lambda s: watch.add(s.goal_report()))
    assert sim.won and watch.settled and sim.step_count == replay.steps
    assert abs(sim.goal_report()[0]["fraction"] - replay.expect["goals"]["all"]) < 1e-12
    view.on_update(WIN_LINGER_SECONDS + 0.1)
    assert isinstance(window.current_view, ResultView)


def test_running_out_of_time_is_a_loss_and_keeps_the_closest_score(window, write_level, progress):
    level = write_level({**POOL, "duration": 0.05})
    view = PlayView(level, window=window, progress=progress)
    window.show_view(view)
    frames(view, 4)
    result = window.current_view
    assert isinstance(result, ResultView) and not result.won and result.next_path is None
    result.on_draw()
    assert result.title.text == "Out of time"
    best = progress.best(level)
    assert best["won"] is False and best["score"] == 0.0
    send(window, "on_key_press", arcade.key.BACKSPACE, 0)  # try again
    assert isinstance(window.current_view, PlayView) and window.current_view.sim.step_count == 0


def test_watching_a_replay_gives_the_headless_outcome_and_ignores_the_mouse(window, write_level, tmp_path):
    level_path = write_level(POOL)
    level = load_level(level_path)
    sim = Simulation(level)
    recorder = Recorder.attach(sim)
    start = sim.world.by_id["crate"].body.position
    sim.grab((start.x, start.y))
    for k in range(50):
        sim.step()
        sim.move((start.x + 0.006 * k, start.y + 0.1))
    sim.release()
    sim.run(0.1)
    replay_path = recorder.save(sim, str(tmp_path / "drag.json"))
    replay = load_replay(replay_path)
    expected = simulate(replay, level)

    view = PlayView(level_path, level=level, replay=replay, window=window, step_budget=None)
    window.show_view(view)
    x, y = screen(view, (0.9, 0.1))
    send(window, "on_mouse_press", x, y, arcade.MOUSE_BUTTON_LEFT, 0)
    for _ in range(40):
        view.on_update(1.0 / 60.0)
    view.on_draw()
    assert view.sim.step_count == replay.steps and view.clock.paused
    assert "replay finished" in view.message and "REPLAY" in view.hud.state.text
    assert view.sim.state_hash() == expected.state_hash()
    assert view.sim.world.by_id["crate"].body.position.x > start.x + 0.15


# -- the wait for the kernels --------------------------------------------------------------


def test_the_window_waits_for_the_kernels_then_opens_the_level(window, write_level):
    gate = threading.Event()
    asked = []

    def compiling(solvers, notice):
        asked.append(solvers)
        notice("compiling the simulation kernels...")
        assert gate.wait(30)

    path = write_level(POOL)
    preparation = Preparation(["pbf"], warm=compiling)
    opened = []

    def then():
        opened.append(PlayView(path, window=window))
        return opened[-1]

    view = LoadingView(preparation, then, what="'Pool'", window=window)
    rate = window._draw_rate
    window.show_view(view)
    frames(view, 3)  # the window is drawn and answers while it waits, a few times a second
    assert window.current_view is view and not opened and asked == [["pbf"]]
    # drawn less often where the CPU draws (this machine's llvmpipe): each frame would be taken from the compile
    expected = SOFTWARE_DRAW_SECONDS if software_rendered(window) else DRAW_SECONDS
    assert window._draw_rate == max(expected, rate) and window._draw_rate > rate
    assert "compiling" in view.status() and "s so far" in view.status()
    gate.set()
    assert preparation.wait(30)
    frames(view, 1)
    assert opened and window.current_view is opened[0] and window._draw_rate == rate
    frames(opened[0], 2)
    assert opened[0].sim.step_count > 0


def test_a_software_renderer_is_told_from_a_graphics_card():
    class Window:
        def __init__(self, renderer):
            self.ctx = type("Context", (), {"info": type("Info", (), {"RENDERER": renderer})()})()

    assert software_rendered(Window("llvmpipe (LLVM 15.0.6, 256 bits)"))
    assert software_rendered(Window("Mesa softpipe"))
    assert not software_rendered(Window("NVIDIA GeForce RTX 3060/PCIe/SSE2"))
    assert not software_rendered(Window("AMD Radeon Graphics (radeonsi, renoir, LLVM 15.0.7, DRM 3.49)"))
    assert not software_rendered(object())  # no context to ask: drawn as on a card
    assert SOFTWARE_DRAW_SECONDS > DRAW_SECONDS


def test_the_solvers_after_the_first_compile_in_helper_processes_only(monkeypatch):
    """The first solver's compile shares this process (the window only shows the wait); the next
    ones run while the window is in use, so they are left to helper processes."""
    import game.sim

    asked = []
    monkeypatch.setattr(game.sim, "warm_up", lambda solvers, notice=None, elsewhere=False: asked.append(
        (solvers, elsewhere)))
    preparation = Preparation(["pbf", "clavet", "flip"])
    assert preparation.wait(30)
    assert asked == [(["pbf"], False), (["clavet"], True), (["flip"], True)]


def test_a_view_that_needs_one_solver_waits_for_that_one_only(window, write_level):
    second = threading.Event()
    calls = []

    def warm(solvers, notice):
        calls.append(solvers)
        if solvers == ["clavet"]:
            assert second.wait(30)

    preparation = Preparation(["pbf", "clavet"], warm=warm)
    path = write_level(POOL)
    view = LoadingView(preparation, lambda: PlayView(path, window=window), solver="pbf", window=window)
    window.show_view(view)
    for _ in range(300):
        frames(view, 1)
        if window.current_view is not view:
            break
    assert isinstance(window.current_view, PlayView) and not preparation.done
    assert preparation.ready == {"pbf"} and not preparation.ready_for("clavet") and calls == [["pbf"], ["clavet"]]
    second.set()
    assert preparation.wait(30) and preparation.ready_for("clavet") and preparation.ready == {"pbf", "clavet"}


def test_the_level_list_opens_with_the_most_used_solver_and_a_level_of_the_other_waits(window, write_level,
                                                                                          progress):
    assert solver_order(["pbf", "clavet", "pbf", None]) == ["pbf", "clavet"]
    assert solver_order(["clavet"]) == ["clavet", "pbf"] and solver_order([]) == ["clavet", "pbf"]
    assert solver_order(["flip", "pbf", "flip"]) == ["flip", "pbf", "clavet"]  # the grid solver when asked
    water = write_level({**POOL, "name": "Water", "fluid": {"spacing": 0.04, "solver": "pbf"}}, "a.json")
    honey = write_level({**POOL, "name": "Honey", "fluid": {"spacing": 0.04, "solver": "clavet"}}, "b.json")
    second = threading.Event()

    def warm(solvers, notice):
        if solvers == ["clavet"]:
            assert second.wait(30)

    preparation = Preparation(["pbf", "clavet"], warm=warm)
    for _ in range(300):
        if preparation.ready_for("pbf"):
            break
        threading.Event().wait(0.01)
    assert pending() is preparation and not preparation.done
    levels = LevelSelectView([water, honey], progress, window=window)
    window.show_view(levels)
    levels.selected = 1
    levels.open_selected()  # the honey level's solver still compiles: its wait, Esc back to the list
    waiting = window.current_view
    assert isinstance(waiting, LoadingView) and waiting.solver == "clavet" and "'Honey'" in waiting.line.text
    send(window, "on_key_press", arcade.key.ESCAPE, 0)
    assert window.current_view is levels
    levels.selected = 0
    levels.open_selected()  # the water level's solver is ready: it opens at once
    assert isinstance(window.current_view, PlayView) and window.current_view.level.name == "Water"
    window.show_view(levels)
    levels.selected = 1
    levels.open_selected()
    waiting = window.current_view
    second.set()
    assert preparation.wait(30)
    frames(waiting, 1)
    assert isinstance(window.current_view, PlayView) and window.current_view.level.name == "Honey"


def test_a_solver_prepared_on_demand_is_compiled_when_a_level_asks_for_it():
    calls = []
    preparation = Preparation(["pbf"], warm=lambda solvers, notice: calls.append(solvers))
    assert preparation.wait(30) and preparation.ready_for("pbf")
    assert not preparation.ready_for("flip")  # never asked for: not ready, though all it had is done
    preparation.add("flip")
    assert preparation.wait(30) and preparation.ready_for("flip") and calls == [["pbf"], ["flip"]]
    preparation.add("pbf")  # prepared already: nothing more
    assert preparation.wait(30) and calls == [["pbf"], ["flip"]]


def test_a_solver_asked_for_while_others_prepare_comes_next():
    calls = []
    first = threading.Event()

    def warm(solvers, notice):
        calls.append(solvers)
        if solvers == ["clavet"]:
            assert first.wait(30)

    preparation = Preparation(["clavet", "pbf"], warm=warm)
    for _ in range(300):
        if calls:
            break
        threading.Event().wait(0.01)
    preparation.add("flip")  # while clavet prepares: flip before pbf
    first.set()
    assert preparation.wait(30) and calls == [["clavet"], ["flip"], ["pbf"]]


def test_a_failed_preparation_stays_on_the_screen_with_its_reason(window):
    def broken(solvers, notice):
        raise RuntimeError("no compiler for this machine")

    preparation = Preparation(warm=broken)
    with pytest.raises(RuntimeError):
        preparation.wait(30)
    back = arcade.View(window)
    view = LoadingView(preparation, lambda: pytest.fail("nothing to open"), back=back, window=window)
    window.show_view(view)
    frames(view, 2)
    assert window.current_view is view and "no compiler for this machine" in view.status()
    send(window, "on_key_press", arcade.key.ESCAPE, 0)
    assert window.current_view is back

    def refused():
        raise ValueError("the level has no water")

    def second_broken(solvers, notice):
        if solvers == ["clavet"]:
            raise RuntimeError("no compiler for this machine")

    preparation = Preparation(["pbf", "clavet"], warm=second_broken)
    with pytest.raises(RuntimeError):
        preparation.wait(30)
    other = arcade.View(window)
    view = LoadingView(preparation, lambda: other, solver="pbf", window=window)
    window.show_view(view)
    frames(view, 1)  # its own solver is ready: the other's failure does not keep it waiting
    assert window.current_view is other

    view = LoadingView(Preparation(warm=lambda solvers, notice: None), refused, window=window)
    window.show_view(view)
    assert view.preparation.wait(30)
    frames(view, 1)
    assert window.current_view is view and "cannot play: the level has no water" in view.status()
    window.show_view(back)


# -- the command line ---------------------------------------------------------------------


# the game's loop replaced by a few frames: which views the window showed, in order
DRIVE_PLAY = """
import sys, time, arcade
import game.cli
shown = []
def run(view):
    window = view.window
    window.show_view(view)
    shown.append(type(window.current_view).__name__)
    deadline = time.time() + 300
    while type(window.current_view).__name__ == "LoadingView" and time.time() < deadline:
        window.dispatch_event("on_update", 1 / 60)
        window.dispatch_events()
        window.current_view.on_draw()
        time.sleep(0.01)
    shown.append(type(window.current_view).__name__)
    window.close()
arcade.run = run
code = game.cli.main(["play", sys.argv[1]])
print(code, *shown)
"""


def test_play_opens_its_window_first_and_the_level_once_the_kernels_are_ready(tmp_path, write_level):
    level = write_level(POOL)
    env = dict(os.environ, ARCADE_HEADLESS="1", XDG_DATA_HOME=str(tmp_path))
    env.setdefault("PYTHONPATH", str(Path(__file__).resolve().parents[1]))
    proc = subprocess.run([sys.executable, "-c", DRIVE_PLAY, str(level)], capture_output=True, text=True, env=env,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["0", "LoadingView", "PlayView"], proc.stdout + proc.stderr


# the kernels' preparation: was arcade imported already when play started it?
PREPARE_FIRST = """
import sys
import game.app.preparation as preparation
def started(self, *args, **kwargs):
    raise SystemExit(3 if "arcade" in sys.modules else 0)
preparation.Preparation.__init__ = started
import game.cli
game.cli.main(["play", sys.argv[1]])
"""


def test_play_starts_the_kernels_before_it_imports_arcade(tmp_path, write_level):
    """On an empty cache the compile is the first start's whole wait: it starts before arcade loads
    (about half a second of a first start's, a window's process)."""
    level = write_level(POOL)
    env = dict(os.environ, ARCADE_HEADLESS="1", XDG_DATA_HOME=str(tmp_path))
    env.setdefault("PYTHONPATH", str(Path(__file__).resolve().parents[1]))
    proc = subprocess.run([sys.executable, "-c", PREPARE_FIRST, str(level)], capture_output=True, text=True, env=env,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_play_and_edit_bad_input_is_one_line_and_exit_2(tmp_path, write_level, capsys, monkeypatch):
    level = write_level(POOL)
    cases = [
        (["play", str(tmp_path / "missing.json")], "missing.json", None),
        (["play", "--replay", str(tmp_path / "missing.json")], "missing.json", None),
        (["play", str(level), "--replay", str(level)], "not both", None),
        (["play", str(level), "--frames", "0"], "--frames", None),
        (["play", str(level)], "SPLASHBOX_MSAA", "lots"),
        (["edit", str(tmp_path / "missing.tmx")], "no such file", None),
    ]
    for argv, words, msaa in cases:
        if msaa is None:
            monkeypatch.delenv("SPLASHBOX_MSAA", raising=False)
        else:
            monkeypatch.setenv("SPLASHBOX_MSAA", msaa)
        assert main(argv) == 2, argv
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and words in lines[0], lines


def test_play_runs_headless_for_a_few_frames(tmp_path, write_level):
    level = write_level(POOL)
    proc = run_cli("play", level, "--frames", "3", env={"ARCADE_HEADLESS": "1", "XDG_DATA_HOME": str(tmp_path)})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("3 frames in ") and "particles" in proc.stdout
