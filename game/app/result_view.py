"""The result screen: won or out of time, how much of each goal was collected, the best so far.

Enter: the next level (after a win) or try again; Backspace: try again; Esc: the level list.
The finished level stays drawn, dimmed, behind the text.
"""

from __future__ import annotations

import arcade

from game.app.campaign import describe_best
from game.app.hud import DIM, FONT, GOOD, TEXT, WARN
from game.level import LevelError
from game.render.scene import percent

SHADE = (10, 11, 14, 200)
BAR_BACK = (60, 64, 70, 255)


class ResultView(arcade.View):
    """Shown when a PlayView ends; ``play`` is that view (its level, simulation and campaign)."""

    def __init__(self, play, *, won: bool, window=None):
        super().__init__(window or play.window)
        self.play = play
        self.won = won
        sim = play.sim
        self.goals = sim.goal_report()
        self.seconds = (sim.won_step or sim.step_count) * sim.dt if won else sim.time
        self.next_path = self._next_level() if won else None
        best = play.progress.best(play.level_path) if play.progress is not None else None
        title = "Level complete!" if won else "Out of time"
        lines = [f"{play.level.name or play.level_path.stem}: "
                 + (f"won in {self.seconds:.1f} s" if won else f"{self.seconds:.1f} s, goal not reached")]
        if play.progress is not None:
            lines.append(("new best! " if play.improved else "best: ") + describe_best(best))
        if play.saved_replay:
            lines.append(f"replay saved: {play.saved_replay}")
        keys = "Enter next level   " if self.next_path else "Enter try again   "
        keys += "Backspace try again   Esc levels"
        self.title = arcade.Text(title, 0, 0, GOOD if won else WARN, 30, bold=True, font_name=FONT,
                                 anchor_x="center")
        self.lines = [arcade.Text(t, 0, 0, TEXT, 13, font_name=FONT, anchor_x="center") for t in lines]
        self.goal_texts = [
            arcade.Text(f"{g['id']}: {percent(g['fraction'])} collected of {percent(g['target'])}",
                        0, 0, GOOD if g["met"] else TEXT, 12, font_name=FONT, anchor_x="center")
            for g in self.goals
        ]
        self.keys = arcade.Text(keys, 0, 0, DIM, 11, font_name=FONT, anchor_x="center")

    def _next_level(self):
        paths = self.play.campaign
        if self.play.level_path in paths:
            k = paths.index(self.play.level_path)
            if k + 1 < len(paths):
                return paths[k + 1]
        return None

    def on_draw(self) -> None:
        play = self.play
        play.scene.draw(play.camera, look=play.look, pixel_ratio=play.pixel_ratio)
        self.window.default_camera.use()
        w, h = self.window.width, self.window.height
        arcade.draw_lrbt_rectangle_filled(0, w, 0, h, SHADE)
        cx = w / 2
        y = h * 0.68
        self.title.position = (cx, y)
        self.title.draw()
        y -= 44
        for text in self.lines:
            text.position = (cx, y)
            text.draw()
            y -= 24
        y -= 8
        for goal, text in zip(self.goals, self.goal_texts):
            text.position = (cx, y)
            text.draw()
            y -= 14
            share = min(goal["fraction"] / goal["target"], 1.0) if goal["target"] > 0 else 1.0
            arcade.draw_lrbt_rectangle_filled(cx - 150, cx + 150, y - 6, y + 4, BAR_BACK)
            arcade.draw_lrbt_rectangle_filled(cx - 150, cx - 150 + 300 * share, y - 6, y + 4,
                                              GOOD if goal["met"] else WARN)
            y -= 28
        self.keys.position = (cx, max(y - 10, 20))
        self.keys.draw()

    def on_key_press(self, symbol: int, modifiers: int) -> None:
        key = arcade.key
        if symbol in (key.ENTER, key.RETURN, key.NUM_ENTER):
            self._open(self.next_path or self.play.level_path)
        elif symbol in (key.BACKSPACE, key.F2):
            self._open(self.play.level_path)
        elif symbol == key.ESCAPE:
            self.play.back_to_levels()

    def _open(self, path) -> None:
        from game.app.play_view import PlayView

        play = self.play
        level = play.level if path == play.level_path else None
        try:
            view = PlayView(path, level=level, campaign=play.campaign, progress=play.progress, look=play.look,
                            window=self.window)
        except LevelError as err:
            play.back_to_levels(f"cannot open the level: {err}")
            return
        self.window.show_view(view)
