"""The play screen: one level running, drawn as a liquid, driven by the mouse and the keyboard.

Keys: Space pause, N (or .) single step, Backspace (or F2) restart, F (or Tab) double speed,
V liquid / circles look, R record a replay from the start (again: stop), H help line, Esc back
to the level list. The left mouse button grabs the dynamic body under the cursor and drags it.

The simulation advances in fixed steps (StepClock), so what happens depends on the inputs and
the steps they arrive at, not on the frame rate. While a body is held, the pointer's world
position is sent as a ``move`` before each step in which it has moved: the grip follows the
pointer and stands still when it does.

    splashbox play levels/04-crate.json
"""

from __future__ import annotations

import time
from pathlib import Path

import arcade

from game.app.clock import StepClock
from game.app.hud import FONT, GOOD, RECORD, TEXT, WARN, Hud, Smoothed
from game.level import load_level
from game.render.camera import Camera
from game.render.scene import SceneRenderer
from game.replay import SETTLE_LIMIT_SECONDS, GoalWatch, Recorder, ReplayError, next_replay_path
from game.sim import Simulation

STEP_BUDGET_SECONDS = 1.0 / 30.0  # wall time a frame may spend stepping before it drops steps
WIN_LINGER_SECONDS = 2.0  # the won level keeps running this long before the result screen
LOOKS = ("liquid", "circles")


class PlayView(arcade.View):
    """A level being played (or a replay being watched, when ``replay`` is given)."""

    def __init__(self, level_path, *, level=None, campaign=(), progress=None, replay=None,
                 look: str = "liquid", step_budget: float | None = STEP_BUDGET_SECONDS, window=None):
        super().__init__(window)
        self.level_path = Path(level_path)
        self.level = level if level is not None else load_level(level_path)
        self.campaign = list(campaign)
        self.progress = progress
        self.replay = replay
        self.look = look
        self.step_budget = step_budget
        self.hud = Hud(self.level.name or self.level_path.stem)
        self.fps = Smoothed()
        self.sim_ms = Smoothed()
        self.rate = Smoothed()  # simulated seconds per wall second
        self.scene: SceneRenderer | None = None
        # a won recording is saved once its goals have settled (GoalWatch), watched from the win on
        self.settling: GoalWatch | None = None
        self.message = ""
        self.message_color = GOOD
        self.speed = 1.0
        self.banner = arcade.Text("Goal reached!", 0, 0, GOOD, 28, bold=True, font_name=FONT, anchor_x="center",
                                  anchor_y="center")
        self.restart(record=False)

    # -- the level ------------------------------------------------------------------------
    def restart(self, record: bool) -> None:
        """Start the level afresh; with ``record``, every input from now on goes into a replay."""
        self._keep_settling_replay()
        dt = self.replay.dt if self.replay is not None else None
        self.sim = Simulation(self.level, dt=dt)
        if self.scene is None:
            self.scene = SceneRenderer(self.window.ctx, self.sim)
        else:
            self.scene.reset(self.sim)
        self.clock = StepClock(self.sim.dt)
        self.clock.speed = self.speed
        self.replay_events = self.replay.events_by_step() if self.replay is not None else None
        self.recorder = Recorder.attach(self.sim) if record else None
        self.holding = False
        self.pointer: tuple[float, float] | None = None
        self.sent_pointer: tuple[float, float] | None = None  # the grip's last target
        self.won_for: float | None = None  # wall seconds since the level was won
        self.saved_replay: str | None = None
        self.settling = None
        self.improved = False
        self.ended = False

    @property
    def camera(self) -> Camera:
        return Camera(self.level.world.size, self.window.get_size())

    @property
    def pixel_ratio(self) -> float:
        """Framebuffer pixels per window unit (2 on a high-density display)."""
        return self.window.get_framebuffer_size()[0] / max(self.window.width, 1)

    def on_update(self, delta_time: float) -> None:
        if delta_time > 0:
            self.fps.add(1.0 / delta_time)
        due = self.clock.advance(delta_time)
        start = time.perf_counter()
        done = 0
        for _ in range(due):
            if self.step_budget is not None and done and time.perf_counter() - start > self.step_budget:
                self.clock.drop(due - done)
                break
            if not self._step():
                break
            done += 1
            if self.settling is not None:
                self.settling.add(self.sim.goal_report())
        self.sim_ms.add(1000.0 * (time.perf_counter() - start))
        if delta_time > 0 and not self.clock.paused:
            self.rate.add(done * self.sim.dt / delta_time)
        self._check_end(delta_time)

    def _step(self) -> bool:
        """One simulation step with this step's inputs; False when a watched replay has ended."""
        sim = self.sim
        if self.replay is not None:
            if sim.step_count >= self.replay.steps:
                self.clock.paused = True
                self._say(f"replay finished: {'won' if sim.won else 'not won'}", GOOD if sim.won else WARN)
                return False
            for event in self.replay_events.get(sim.step_count, ()):
                sim.push_input(event)
        elif (self.holding and self.pointer is not None and self.pointer != self.sent_pointer
              and sim.world.grip is not None):
            sim.move(self.pointer)
            self.sent_pointer = self.pointer
        sim.step()
        return True

    def _check_end(self, delta_time: float) -> None:
        sim = self.sim
        if self.ended or self.replay is not None:
            return
        if sim.won and self.won_for is None:
            self.won_for = 0.0
            self._record_result(won=True)
            if self.recorder is not None:
                self.settling = GoalWatch(sim.dt)
                self._say("goal reached: recording on until the water settles", RECORD)
        if self.won_for is not None:
            self.won_for += delta_time
            lingered = self.won_for >= WIN_LINGER_SECONDS
            if self.settling is not None and (
                    self.settling.settled or sim.time >= sim.duration or (lingered and self.clock.paused)
                    or (sim.step_count - (sim.won_step or sim.step_count)) * sim.dt >= SETTLE_LIMIT_SECONDS):
                self._save_replay()  # settled, out of time, or paused (saved as it stands)
            if lingered and self.settling is None:  # the result screen waits for the recording to settle
                self._finish(won=True)
        elif sim.goals and sim.time >= sim.duration:
            self._record_result(won=False)
            self._finish(won=False)

    def _record_result(self, won: bool) -> None:
        if self.progress is None:
            return
        sim = self.sim
        seconds = (sim.won_step or sim.step_count) * sim.dt if won else sim.time
        self.improved = self.progress.record(self.level_path, won=won, goals=sim.goal_report(), seconds=seconds)

    def _keep_settling_replay(self) -> None:
        """A won recording still settling is saved as it stands (the level is left or restarted)."""
        if self.settling is not None:
            self._save_replay()

    def _save_replay(self) -> None:
        self.settling = None
        if self.recorder is None:
            return
        try:
            path = self.recorder.save(self.sim, next_replay_path(str(self.level_path)))
        except (ReplayError, OSError) as err:
            self._say(f"replay not saved: {err}", RECORD)
            return
        self.saved_replay = path
        self._say(f"replay saved: {path}", GOOD)

    def _finish(self, won: bool) -> None:
        from game.app.result_view import ResultView

        self.ended = True
        self.window.show_view(ResultView(self, won=won))

    def _say(self, text: str, color=GOOD) -> None:
        self.message = text
        self.message_color = color

    # -- drawing --------------------------------------------------------------------------
    def on_draw(self) -> None:
        camera = self.camera
        self.scene.draw(camera, look=self.look, pixel_ratio=self.pixel_ratio)
        self.window.default_camera.use()
        self.scene.draw_labels(camera)
        self._update_hud()
        self.hud.draw(self.window.width, self.window.height)
        if self.won_for is not None:
            self.banner.position = (self.window.width / 2, self.window.height / 2)
            self.banner.draw()

    def _state(self) -> tuple[str, tuple]:
        parts = []
        color = WARN
        if self.replay is not None:
            parts.append("REPLAY")
            color = TEXT
        if self.recorder is not None:
            parts.append("\u25cf REC")
            color = RECORD
        if self.clock.paused:
            parts.append("PAUSED")
        elif self.clock.behind:
            parts.append(f"slow x{(self.rate.value or 0.0):.2f}")
        if self.clock.speed != 1.0:
            parts.append(f"speed x{self.clock.speed:g}")
        if self.look != "liquid":
            parts.append(self.look)
        if self.sim.won:
            parts.append("GOAL!")
            color = GOOD if self.recorder is None else color
        return "   ".join(parts), color

    def _update_hud(self) -> None:
        state, color = self._state()
        self.hud.update(goals=self.sim.goal_report(), fps=self.fps.value or 0.0, sim_ms=self.sim_ms.value or 0.0,
                        particles=self.sim.particles.count, time=self.sim.time, duration=self.sim.duration,
                        state=state, state_color=color, message=self.message, message_color=self.message_color)

    def on_resize(self, width: int, height: int) -> None:
        # the camera follows the window size on every frame; the key line fits from 640 pixels
        self.hud.show_help = width >= 640

    # -- input ----------------------------------------------------------------------------
    def on_key_press(self, symbol: int, modifiers: int) -> None:
        key = arcade.key
        if symbol == key.SPACE:
            self.clock.toggle_pause()
        elif symbol in (key.N, key.PERIOD):
            self.clock.paused = True
            self.clock.request_step()
        elif symbol in (key.BACKSPACE, key.F2):
            self.restart(record=self.recorder is not None)
            self._say("restarted" + (", recording" if self.recorder else ""), TEXT)
        elif symbol in (key.F, key.TAB):
            self.speed = 2.0 if self.clock.speed == 1.0 else 1.0
            self.clock.speed = self.speed
        elif symbol == key.V:
            self.look = LOOKS[(LOOKS.index(self.look) + 1) % len(LOOKS)]
        elif symbol == key.R:
            self._toggle_recording()
        elif symbol == key.H:
            self.hud.show_help = not self.hud.show_help
        elif symbol == key.ESCAPE:
            self.back_to_levels()

    def _toggle_recording(self) -> None:
        if self.replay is not None:
            self._say("watching a replay: nothing to record", WARN)
        elif self.recorder is not None:
            self.sim.recorder = None
            self.recorder = None
            self.settling = None
            self._say("recording stopped, nothing saved", WARN)
        elif not self.level.path:
            self._say("only a level file can be recorded", WARN)
        else:
            self.restart(record=True)
            self._say("recording from the start: win the level to save the replay", RECORD)

    def back_to_levels(self, message: str = "") -> None:
        from game.app.select_view import LevelSelectView

        self._keep_settling_replay()
        paths = self.campaign or [self.level_path]
        selected = paths.index(self.level_path) if self.level_path in paths else 0
        self.window.show_view(LevelSelectView(paths, self.progress, selected=selected, message=message))

    def _world_point(self, x: float, y: float) -> tuple[float, float]:
        """The window point in world metres, kept inside the world rectangle."""
        wx, wy = self.camera.screen_to_world((x, y))
        w, h = self.level.world.size
        return (min(max(wx, 0.0), w), min(max(wy, 0.0), h))

    def on_mouse_press(self, x: int, y: int, button: int, modifiers: int) -> None:
        if button != arcade.MOUSE_BUTTON_LEFT or self.replay is not None:
            return
        point = self._world_point(x, y)
        self.sim.grab(point)
        self.holding = True
        self.pointer = self.sent_pointer = point

    def on_mouse_drag(self, x: int, y: int, dx: int, dy: int, buttons: int, modifiers: int) -> None:
        if self.holding:
            self.pointer = self._world_point(x, y)

    def on_mouse_release(self, x: int, y: int, button: int, modifiers: int) -> None:
        if button == arcade.MOUSE_BUTTON_LEFT and self.holding:
            self.holding = False
            self.pointer = None
            self.sim.release()
