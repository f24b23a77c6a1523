"""The wait for the simulation kernels, in the window.

On a machine whose numba cache is empty (the first start, or after an upgrade) the kernels take
seconds to compile (docs/performance.md, start-up). ``play`` and ``edit`` start the compile in
the background (:class:`game.app.preparation.Preparation`) and open their window: the window says
what it waits for and how long it has waited (:class:`LoadingView`), the editor can be used at
once, and the view that needs the kernels (a level, the editor's F5) takes over when they are
ready. With a filled cache the wait
is the cache's load, about a second.
"""

from __future__ import annotations

import arcade

from game.app.hud import DIM, FONT, RECORD, TEXT
from game.app.preparation import Preparation
from game.render.scene import BACKGROUND
from game.sim import FIRST_COMPILE

BAR_PX = (360, 6)  # the moving bar under the text: the window is alive while it waits
# How often the wait is drawn: 8 times a second on a graphics card. A software renderer (Mesa's
# llvmpipe, where there is no GPU) takes 45-55 ms of CPU for one frame of it at 1280 x 720 with 4x
# MSAA, which it takes from the compile the window waits for: drawn 8 times a second, 36 % of a
# core (2.85 s in 8 s); twice a second, 10 % (0.8 s), and the bar still moves.
DRAW_SECONDS = 1.0 / 8.0
SOFTWARE_DRAW_SECONDS = 1.0 / 2.0
SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast", "software")

BAR_COLOR = (90, 150, 220, 255)
BAR_TRACK = (40, 44, 50, 255)


def software_rendered(window) -> bool:
    """True when the window's OpenGL is drawn on the CPU (no graphics card)."""
    try:
        renderer = str(window.ctx.info.RENDERER).lower()
    except Exception:  # no context to ask: draw as on a card
        return False
    return any(name in renderer for name in SOFTWARE_RENDERERS)


class LoadingView(arcade.View):
    """Shown while ``preparation`` runs; then ``then()`` makes the view that takes over.

    If the preparation failed, or ``then()`` raised, the error stays on the screen (Esc closes
    the window, or goes back to ``back`` when given) instead of a window that closes without a
    word. ``what`` names what is being prepared (the level's name, "the test play")."""

    def __init__(self, preparation: Preparation, then, *, what: str = "the water simulation", back=None,
                 solver: str | None = None, window=None):
        super().__init__(window)
        self.preparation = preparation
        self.solver = solver  # the solver ``then`` needs (None: wait for every one being prepared)
        self.then = then
        self.back = back
        self.failed: str | None = None
        self._draw_rate: float | None = None  # the window's, while this view lowers it
        self.title = arcade.Text("Splashbox", 0, 0, TEXT, 30, bold=True, font_name=FONT, anchor_x="center")
        self.line = arcade.Text(f"Preparing {what}", 0, 0, TEXT, 15, font_name=FONT, anchor_x="center")
        self.detail = arcade.Text("", 0, 0, DIM, 11, font_name=FONT, anchor_x="center")
        self.why = arcade.Text("", 0, 0, DIM, 10, font_name=FONT, anchor_x="center")
        self.keys = arcade.Text("Esc " + ("back" if back is not None else "quit"), 0, 0, DIM, 10, font_name=FONT)

    def on_show_view(self) -> None:
        self._draw_rate = getattr(self.window, "_draw_rate", None)
        if self._draw_rate is not None:
            every = SOFTWARE_DRAW_SECONDS if software_rendered(self.window) else DRAW_SECONDS
            self.window.set_draw_rate(max(every, self._draw_rate))

    def on_hide_view(self) -> None:
        if self._draw_rate is not None:
            self.window.set_draw_rate(self._draw_rate)

    def status(self) -> str:
        """What the detail line says now."""
        if self.failed is not None:
            return self.failed
        seconds = self.preparation.elapsed()
        if self.preparation.compiling:
            return f"compiling the simulation kernels ({seconds:.0f} s so far)"
        return f"loading the simulation kernels ({seconds:.0f} s)"

    def hint(self) -> str:
        """The line under it: why a first start takes longer."""
        if self.failed is None and self.preparation.compiling:
            return f"only on the first start on this machine: {FIRST_COMPILE}"
        return ""

    def on_update(self, delta_time: float) -> None:
        if self.failed is not None or not self.preparation.ready_for(self.solver):
            return
        # a failure stops the view unless its own solver was ready before another one failed
        if self.preparation.error is not None and self.solver not in self.preparation.ready:
            self._fail(f"the simulation kernels could not be prepared: {self.preparation.error}")
            return
        try:
            view = self.then()
        except Exception as exc:  # e.g. the simulation refused the level: say so, do not vanish
            self._fail(f"cannot play: {exc}")
            return
        self.window.show_view(view)

    def _fail(self, message: str) -> None:
        self.failed = message[:200]
        self.detail.color = RECORD

    def on_draw(self) -> None:
        self.clear(color=BACKGROUND)
        self.window.default_camera.use()
        w, h = self.window.width, self.window.height
        self.title.position = (w / 2, h / 2 + 60)
        self.title.draw()
        self.line.position = (w / 2, h / 2 + 16)
        self.line.draw()
        self.detail.text = self.status()
        self.detail.position = (w / 2, h / 2 - 12)
        self.detail.draw()
        self.why.text = self.hint()
        self.why.position = (w / 2, h / 2 - 32)
        self.why.draw()
        if self.failed is None:
            bw, bh = BAR_PX
            left, bottom = w / 2 - bw / 2, h / 2 - 60
            arcade.draw_lrbt_rectangle_filled(left, left + bw, bottom, bottom + bh, BAR_TRACK)
            # a block sweeping along the track, one pass a second and a half: not a share of the
            # work done (numba does not say how much is left), only that the window is alive
            phase = (self.preparation.elapsed() / 1.5) % 1.0
            block = bw / 5
            x = left + phase * (bw - block)
            arcade.draw_lrbt_rectangle_filled(x, x + block, bottom, bottom + bh, BAR_COLOR)
        self.keys.position = (24, 14)
        self.keys.draw()

    def on_key_press(self, symbol: int, modifiers: int) -> bool:
        if symbol == arcade.key.ESCAPE:
            if self.back is not None:
                self.window.show_view(self.back)
            else:
                self.window.close()
            return True
        return False
