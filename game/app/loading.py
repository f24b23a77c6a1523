"""The wait for the simulation kernels, in the window.

On a machine whose numba cache is empty (the first start, or after an upgrade) the kernels take
seconds to compile (docs/performance.md, start-up). ``play`` and ``edit`` open their window
first and compile in the background (:class:`Preparation`, :func:`game.sim.warm_up` on a thread
of its own, with its helper process): the window says what it waits for and how long it has
waited (:class:`LoadingView`), the editor can be used at once, and the view that needs the
kernels (a level, the editor's F5) takes over when they are ready. With a filled cache the wait
is the cache's load, about a second.
"""

from __future__ import annotations

import threading
import time

import arcade

from game.app.hud import DIM, FONT, RECORD, TEXT
from game.render.scene import BACKGROUND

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


_running: list = []  # the preparation started last (views opened later consult it)


def pending():
    """The :class:`Preparation` started last in this process, or None."""
    return _running[-1] if _running else None


# Solvers prepared only when a level asks for one (the campaign's list names the solvers its levels
# use; Preparation.add): the grid solver's kernels take 18 s to compile on an empty cache here,
# after the others', work a session of particle-solver levels does not need.
ON_DEMAND = ("flip",)


def solver_order(solvers) -> list[str]:
    """The solvers to prepare, those most used in ``solvers`` (the levels' solvers) first: every
    one of them, and every other solver but those prepared on demand (``ON_DEMAND``)."""
    from collections import Counter

    from game.fluid.presets import SOLVERS

    counts = Counter(s for s in solvers if s)
    wanted = [s for s in SOLVERS if counts[s] or s not in ON_DEMAND]
    return sorted(wanted, key=lambda s: (-counts[s], SOLVERS.index(s)))


class Preparation:
    """``warm(solvers, notice=...)`` on a background thread (default :func:`game.sim.warm_up`;
    with ``elsewhere`` its compile runs in helper processes only, leaving this process's
    interpreter to the window: an editor being used while it compiles then stalls for 0.2 s at
    worst instead of 1.2 s, but the compile takes 1-4 s longer, so ``play``, whose window only
    shows the wait, compiles its first solver in this process as well; the solvers after it, which
    compile while the window is in use, always go to helper processes).

    ``solvers`` is None (every solver, in one call) or a list, warmed one after another in its
    order: ``ready`` holds those done, so a view that needs one solver waits for that one only
    (:meth:`ready_for`). ``notice`` (if given) receives warm_up's messages as well (the terminal
    keeps them). ``done`` once all have returned or one raised; ``error`` is what it raised (None
    when it worked); ``compiling`` once warm_up said it compiles (the cache lacked the kernels)."""

    def __init__(self, solvers=None, *, notice=None, warm=None, elsewhere: bool = False):
        if warm is None:
            from game.sim import warm_up

            def warm(solvers, notice):
                # the solvers after the first one compile in helper processes only: by then the
                # window is in use (the list, a level), and a compile on a thread of this process
                # holds the interpreter for up to a second at a time (LLVM's calls), which the
                # frames would wait for
                return warm_up(solvers, notice=notice, elsewhere=elsewhere or bool(self.ready))
        self.solvers = list(solvers) if solvers is not None else None
        self.ready: set[str] = set()
        self.started = time.perf_counter()
        self.finished: float | None = None
        self.compiling = False
        self.error: BaseException | None = None
        self._notice = notice
        self._warm = warm
        self._done = threading.Event()
        self._lock = threading.Lock()
        self._next = 0  # the next of ``solvers`` to prepare
        _running[:] = [self]
        self._start()

    def _start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="splashbox-kernels", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        """The worker. Each way out says it is done under the lock, once, where it decides to stop:
        a solver add() queues before that is prepared by this thread, one after it by a new one
        (a thread that said so later could end the new one's wait)."""
        try:
            if self.solvers is None:
                self._warm(None, notice=self._on_notice)
                with self._lock:
                    self._finish()
                return
            while True:
                with self._lock:
                    if self._next >= len(self.solvers):
                        self._finish()
                        return
                    solver = self.solvers[self._next]
                self._warm([solver], notice=self._on_notice)
                with self._lock:
                    self.ready.add(solver)
                    self._next += 1
        except BaseException as exc:  # shown by the window that waits (and re-raised by wait())
            with self._lock:
                self.error = exc
                self._finish()

    def _finish(self) -> None:
        self.finished = time.perf_counter()
        self._done.set()

    def add(self, solver: str) -> None:
        """Prepare ``solver`` as well, next (after the one preparing now), if it is not prepared or
        queued: a level of a solver prepared on demand (``ON_DEMAND``) waits for it alone. Nothing
        when this prepares every solver at once or failed."""
        with self._lock:
            if self.solvers is None or self.error is not None or solver in self.solvers:
                return
            if self._done.is_set():  # the thread has finished: a new one for the new solver
                self.solvers.append(solver)
                self._done.clear()
                self.started = time.perf_counter()  # the wait shown is this solver's
                self.finished = None
                self.compiling = False
                self._start()
            else:
                self.solvers.insert(self._next + 1, solver)

    def _on_notice(self, message: str) -> None:
        if not self._done.is_set():
            self.compiling = True
        if self._notice is not None:
            self._notice(message)

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def ready_for(self, solver: str | None) -> bool:
        """True once ``solver``'s kernels are ready (None: all it prepares), or the preparation
        failed. A solver it does not prepare is not ready (:meth:`add` it)."""
        if self.error is not None or (self.done and (solver is None or self.solvers is None)):
            return True
        return solver is not None and solver in self.ready

    def elapsed(self) -> float:
        """Seconds since it started (until it finished, once it has)."""
        end = self.finished if self.finished is not None else time.perf_counter()
        return end - self.started

    def wait(self, timeout: float | None = None) -> bool:
        """Block until done (True) or ``timeout`` seconds (False); re-raises what the warm-up raised."""
        if not self._done.wait(timeout):
            return False
        if self.error is not None:
            raise self.error
        return True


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
            return "only on the first start on this machine: 10-20 s on 2 cores"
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
