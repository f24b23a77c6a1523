"""The particle loops' threads: a kernel over ``[0, count)`` runs as one contiguous range per thread.

Every per-particle kernel is compiled with ``nogil=True`` and takes the range ``start, stop`` it
covers as its first two arguments; :func:`split` runs the first range in the calling thread
and the others in a small pool of worker threads, and returns when all are done. Each particle
writes only its own slots and reads what no range writes (the kernels gather), so the result
is the same bits for any thread count.

The kernels are plain loops, not numba ``prange`` loops: numba's parallel transform made a cold
start compile for 34 s instead of 21 s. One kernel stays a ``prange`` loop on numba's own
threads, the swept clamp (:func:`game.physics.sweep.sweep_particles`): compiled as a plain loop it
ran at half the speed (docs/performance.md).

The thread count is numba's setting (``NUMBA_NUM_THREADS``, by default the number of cores)
unless :func:`set_threads` changed it, for both pools.
"""

from __future__ import annotations

import os
import threading

import numba

# below this many particles a kernel runs in the calling thread: handing a range to a worker
# costs about 25 microseconds, what a neighbour pass over a few hundred particles takes
MIN_SPLIT = 512

_threads = max(1, int(numba.config.NUMBA_NUM_THREADS))
_workers: list[_Worker] = []
_lock = threading.Lock()  # one split at a time (and no change of the count during one)


class _Worker:
    """A thread that runs one kernel range each time it is handed one. Two bare locks make the
    handoff (about 25 us a round trip here, against 60 for a thread pool's futures)."""

    def __init__(self, name: str):
        self._go = threading.Lock()
        self._go.acquire()
        self._done = threading.Lock()
        self._done.acquire()
        self._job = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while True:
            self._go.acquire()
            job = self._job
            if job is None:
                self._done.release()
                return
            kernel, args = job
            try:
                kernel(*args)
            except BaseException as error:  # handed back to the caller by wait()
                self._error = error
            self._done.release()

    def start(self, kernel, args) -> None:
        self._job = (kernel, args)
        self._go.release()

    def wait(self) -> None:
        self._done.acquire()
        error, self._error = self._error, None
        if error is not None:
            raise error

    def stop(self) -> None:
        self._job = None
        self._go.release()
        self._done.acquire()
        self._thread.join()


def _forget_workers() -> None:
    """In a forked child the workers' threads do not exist: start new ones when needed."""
    global _lock
    _workers.clear()
    _lock = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_workers)


def threads() -> int:
    """How many threads a kernel over many particles runs on."""
    return _threads


def set_threads(count: int) -> int:
    """Run the kernels on ``count`` threads (at least one); returns the previous count."""
    global _threads
    count = max(1, int(count))
    with _lock:
        previous = _threads
        if count != _threads:
            for worker in _workers:
                worker.stop()
            _workers.clear()
        _threads = count
    numba.set_num_threads(min(count, numba.config.NUMBA_NUM_THREADS))
    return previous


def start() -> None:
    """Start the worker threads now rather than at the first large kernel (the warm-up does)."""
    with _lock:
        _spawn(_threads)


def _spawn(parts: int) -> None:
    while len(_workers) < parts - 1:
        _workers.append(_Worker(f"splashbox-kernel-{len(_workers) + 1}"))


def ranges(count: int, parts: int) -> list[tuple[int, int]]:
    """``[0, count)`` cut into ``parts`` contiguous ranges, as equal as they come."""
    return [(count * k // parts, count * (k + 1) // parts) for k in range(parts)]


def split(kernel, count: int, *args) -> None:
    """``kernel(start, stop, *args)`` over ``[0, count)``, one contiguous range per thread."""
    parts = _threads if count >= MIN_SPLIT else 1
    if parts == 1:
        kernel(0, count, *args)
        return
    with _lock:
        _spawn(parts)
        cuts = ranges(count, parts)
        for worker, (lo, hi) in zip(_workers, cuts[1:]):
            worker.start(kernel, (lo, hi) + args)
        lo, hi = cuts[0]
        try:
            kernel(lo, hi, *args)
        finally:
            for worker in _workers[:parts - 1]:
                worker.wait()
