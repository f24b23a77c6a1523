"""The heads-up display of the play view: a band of text at the top of the window.

Row one: the level, its goals' progress and the game's state (paused, speed, recording).
Row two: frames per second, simulation milliseconds per frame, particles, simulated time.
Row three: the keys. ``arcade.Text`` objects are made once and re-laid out only when their
text changes.
"""

from __future__ import annotations

import arcade

from game.render.camera import HUD_PX
from game.render.scene import percent

BAND = (14, 15, 18, 235)
TEXT = (222, 224, 228, 255)
DIM = (150, 154, 162, 255)
GOOD = (130, 225, 140, 255)
WARN = (245, 190, 80, 255)
RECORD = (240, 80, 70, 255)
FONT = ("DejaVu Sans", "Arial", "calibri")
HELP = ("Space pause   N step   Backspace restart   F speed x2   V look   R record   "
        "H help   Esc levels   mouse: drag a body")


class Smoothed:
    """An exponential moving average (what the HUD shows of noisy per-frame numbers).

    >>> s = Smoothed(0.5); _ = s.add(10.0); s.add(20.0)
    15.0
    """

    def __init__(self, weight: float = 0.1):
        self.weight = weight
        self.value: float | None = None

    def add(self, sample: float) -> float:
        self.value = sample if self.value is None else self.value + self.weight * (sample - self.value)
        return self.value


def goal_text(goals: list[dict]) -> str:
    """``spill 12% / 35%`` for each goal, with a tick when it is met.

    >>> goal_text([{"id": "spill", "fraction": 0.123, "target": 0.35, "met": False}])
    'spill 12% / 35%'
    """
    parts = []
    for g in goals:
        mark = " \u2713" if g["met"] else ""
        parts.append(f"{g['id']} {percent(g['fraction'])} / {percent(g['target'])}{mark}")
    return "   ".join(parts)


class Hud:
    """Draws the band; the play view sets its fields every frame."""

    def __init__(self, title: str):
        self.title = arcade.Text(title, 0, 0, TEXT, 12, bold=True, font_name=FONT)
        self.goals = arcade.Text("", 0, 0, TEXT, 12, font_name=FONT)
        self.state = arcade.Text("", 0, 0, WARN, 12, bold=True, font_name=FONT, anchor_x="right")
        self.stats = arcade.Text("", 0, 0, DIM, 10, font_name=FONT)
        self.message = arcade.Text("", 0, 0, GOOD, 10, font_name=FONT, anchor_x="right")
        self.help = arcade.Text(HELP, 0, 0, DIM, 9, font_name=FONT)
        self.show_help = True

    @staticmethod
    def _set(text: arcade.Text, value: str, color=None) -> None:
        if text.text != value:
            text.text = value
        if color is not None and tuple(text.color) != tuple(color):
            text.color = color

    def update(self, *, goals: list[dict], fps: float, sim_ms: float, particles: int, time: float,
               duration: float, state: str, state_color=WARN, message: str = "", message_color=GOOD) -> None:
        self._set(self.goals, goal_text(goals), GOOD if goals and all(g["met"] for g in goals) else TEXT)
        self._set(self.state, state, state_color)
        self._set(self.stats, f"{fps:5.1f} fps   sim {sim_ms:6.1f} ms/frame   {particles} particles   "
                              f"t {time:5.2f} / {duration:.0f} s")
        self._set(self.message, message, message_color)

    def draw(self, width: int, height: int) -> None:
        arcade.draw_lrbt_rectangle_filled(0, width, height - HUD_PX, height, BAND)
        self.title.position = (12, height - 18)
        self.goals.position = (24 + self.title.content_width, height - 18)
        self.state.position = (width - 12, height - 18)
        self.stats.position = (12, height - 34)
        self.message.position = (width - 12, height - 34)
        for text in (self.title, self.goals, self.state, self.stats, self.message):
            text.draw()
        if self.show_help:
            self.help.position = (12, height - 50)
            self.help.draw()
