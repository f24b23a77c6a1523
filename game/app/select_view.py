"""The level list: the campaign in order, each level with its description and best result.

Up / Down (or the mouse) choose, Enter (or a click) plays, Esc quits.

    splashbox play
"""

from __future__ import annotations

from pathlib import Path

import arcade

from game.app.campaign import describe_best, load_campaign
from game.app.hud import DIM, FONT, GOOD, RECORD, TEXT, WARN
from game.level import LevelError
from game.render.scene import BACKGROUND

ROW_PX = 62
TOP_PX = 120  # title area
ROW_FILL = (34, 37, 42, 255)
ROW_SELECTED = (48, 70, 100, 255)
ROW_EDGE = (90, 150, 220, 255)


class LevelSelectView(arcade.View):
    """The campaign ``paths`` (level files in play order) with the results kept in ``progress``."""

    def __init__(self, paths, progress=None, *, selected: int = 0, message: str = "", window=None):
        super().__init__(window)
        self.paths = [Path(p) for p in paths]
        self.progress = progress
        self.entries = load_campaign(self.paths)
        self.selected = min(max(selected, 0), max(len(self.entries) - 1, 0))
        self.first = 0  # first row shown (the list scrolls to keep the selected row visible)
        self.title = arcade.Text("Splashbox", 0, 0, TEXT, 30, bold=True, font_name=FONT)
        self.subtitle = arcade.Text("Steer the water into the goals. Drag the wooden bodies with the mouse.",
                                    0, 0, DIM, 12, font_name=FONT)
        self.keys = arcade.Text("Up/Down choose   Enter play   Esc quit", 0, 0, DIM, 10, font_name=FONT)
        problem = progress.problem if progress is not None else None
        self.message = arcade.Text(message or problem or "", 0, 0, RECORD, 11, font_name=FONT)
        self.rows = []
        for k, entry in enumerate(self.entries):
            best = progress.best(entry.path) if progress is not None else None
            name = arcade.Text(f"{k + 1}.  {entry.name}", 0, 0, TEXT, 15, bold=True, font_name=FONT)
            detail_text = entry.error or entry.description or entry.path.name
            detail = arcade.Text(detail_text[:140], 0, 0, RECORD if entry.error else DIM, 10, font_name=FONT)
            color = GOOD if best and best.get("won") else (WARN if best else DIM)
            result = arcade.Text(describe_best(best), 0, 0, color, 12, font_name=FONT, anchor_x="right")
            self.rows.append((name, detail, result))

    def visible_rows(self) -> int:
        return max(1, int((self.window.height - TOP_PX - 40) // ROW_PX))

    def row_rect(self, k: int) -> tuple[float, float, float, float]:
        """left, right, bottom, top of row ``k`` (an index into the campaign) on the window."""
        top = self.window.height - TOP_PX - (k - self.first) * ROW_PX
        return (24.0, self.window.width - 24.0, top - ROW_PX + 6, top)

    def _scroll(self) -> None:
        shown = self.visible_rows()
        if self.selected < self.first:
            self.first = self.selected
        elif self.selected >= self.first + shown:
            self.first = self.selected - shown + 1

    def on_draw(self) -> None:
        self.clear(color=BACKGROUND)
        self.window.default_camera.use()
        h = self.window.height
        self.title.position = (24, h - 56)
        self.title.draw()
        self.subtitle.position = (24, h - 86)
        self.subtitle.draw()
        self._scroll()
        for k in range(self.first, min(len(self.rows), self.first + self.visible_rows())):
            left, right, bottom, top = self.row_rect(k)
            chosen = k == self.selected
            arcade.draw_lrbt_rectangle_filled(left, right, bottom, top, ROW_SELECTED if chosen else ROW_FILL)
            if chosen:
                arcade.draw_lrbt_rectangle_outline(left, right, bottom, top, ROW_EDGE, 2)
            name, detail, result = self.rows[k]
            name.position = (left + 14, top - 24)
            detail.position = (left + 40, top - 44)
            result.position = (right - 14, top - 24)
            for text in (name, detail, result):
                text.draw()
        self.message.position = (24, 34)
        self.message.draw()
        self.keys.position = (24, 14)
        self.keys.draw()

    def row_at(self, x: float, y: float) -> int | None:
        for k in range(self.first, min(len(self.rows), self.first + self.visible_rows())):
            left, right, bottom, top = self.row_rect(k)
            if left <= x <= right and bottom <= y <= top:
                return k
        return None

    def open_selected(self) -> None:
        from game.app.play_view import PlayView

        if not self.entries:
            return
        entry = self.entries[self.selected]
        if entry.error:
            self.message.text = entry.error
            return
        from game.app.loading import LoadingView
        from game.app.preparation import pending

        def play():
            return PlayView(entry.path, campaign=self.paths, progress=self.progress, window=self.window)

        preparation = pending()
        if preparation is not None and not preparation.ready_for(entry.solver):
            # its solver's kernels still compile (the list opened once the most used one was
            # ready), or they are prepared only when a level asks for them
            preparation.add(entry.solver)
            self.window.show_view(LoadingView(preparation, play, what=repr(entry.name), back=self,
                                              solver=entry.solver, window=self.window))
            return
        try:
            view = play()
        except LevelError as err:
            self.message.text = str(err)
            return
        self.window.show_view(view)

    def on_key_press(self, symbol: int, modifiers: int) -> None:
        key = arcade.key
        if symbol in (key.UP, key.W):
            self.selected = max(self.selected - 1, 0)
        elif symbol in (key.DOWN, key.S):
            self.selected = min(self.selected + 1, max(len(self.entries) - 1, 0))
        elif symbol in (key.ENTER, key.RETURN, key.NUM_ENTER, key.SPACE):
            self.open_selected()
        elif symbol == key.ESCAPE:
            self.window.close()

    def on_mouse_motion(self, x: int, y: int, dx: int, dy: int) -> None:
        k = self.row_at(x, y)
        if k is not None:
            self.selected = k

    def on_mouse_press(self, x: int, y: int, button: int, modifiers: int) -> None:
        k = self.row_at(x, y)
        if k is not None and button == arcade.MOUSE_BUTTON_LEFT:
            self.selected = k
            self.open_selected()

    def on_mouse_scroll(self, x: int, y: int, scroll_x: float, scroll_y: float) -> None:
        step = -1 if scroll_y > 0 else 1
        self.selected = min(max(self.selected + step, 0), max(len(self.entries) - 1, 0))
