"""The simulation kernels' preparation, started before the window exists.

On a machine whose numba cache is empty (the first start, or after an upgrade) the kernels take
seconds to compile (docs/performance.md, start-up). ``play`` and ``edit`` start the compile
(:class:`Preparation`: :func:`game.sim.warm_up` on a thread of its own, with its helper process)
before they import arcade and open their window, whose wait (:class:`game.app.loading.LoadingView`)
shows it: this module imports no arcade, so the compile starts while arcade loads.
"""

from __future__ import annotations

import threading
import time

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
