"""The particle loops' threads: a kernel over ``[0, count)`` runs as one contiguous range per thread.

Every per-particle kernel is compiled with ``nogil=True`` and takes the range ``start, stop`` it
covers as its first two arguments; :func:`split` runs the first range in the calling thread
and the others in a small pool of worker threads, and returns when all are done. Each particle
writes only its own slots and reads what no range writes (the kernels gather), so the result
is the same bits for any thread count.

The kernels are plain loops, not numba ``prange`` loops: numba's parallel transform made a cold
start compile for 34 s instead of 21 s. The swept clamp (:func:`game.physics.sweep.sweep_particles`)
was the last ``prange`` loop: as a plain loop it had run at half the speed until it was compiled
without numba's reference counting (docs/performance.md).

A sequence of passes that would each be a :func:`split` (a solver's iterations, whose every pass
reads what the one before wrote for the neighbours) runs as one :func:`cooperate` call instead:
each thread runs the whole sequence over its range and waits for the others between passes at a
:func:`rendezvous` (a barrier polled without the GIL), one handoff for the sequence instead of
one per pass.

The thread count is numba's setting (``NUMBA_NUM_THREADS``, by default the number of cores)
unless :func:`set_threads` changed it (which sets numba's own as well, for any parallel code).
"""

from __future__ import annotations

import os
import platform
import threading

import numba
import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

# below this many particles a kernel runs in the calling thread: handing a range to a worker
# costs about 25 microseconds, what a neighbour pass over a few hundred particles takes
MIN_SPLIT = 512
BLOCK_ROWS = 4096  # rows of a numpy pass a block (blocks): 32 kB a float column

_threads = max(1, int(numba.config.NUMBA_NUM_THREADS))
_workers: list[_Worker] = []
_lock = threading.Lock()  # one split at a time (and no change of the count during one)

# The rendezvous' shared counters: slot 8 t is how many rendezvous thread t has reached in the
# current cooperate call (one cache line per thread), slot 0 of the last line is set when a thread
# failed, so the others stop waiting. Reset at the start of every call.
_LINE = 8
_MAX_THREADS = 64
ABORT = _LINE * _MAX_THREADS
_sync = np.zeros(ABORT + _LINE, dtype=np.int64)
# polls of a rendezvous before each yield of the processor to the scheduler (a few microseconds):
# with more threads than cores a waiting thread must let the one it waits for run
POLLS = 256
_X86 = platform.machine().lower() in ("x86_64", "amd64", "i386", "i686")
_POSIX = os.name == "posix"


@intrinsic
def _load_acquire(typingctx, counters, index):
    """``counters[index]`` read with acquire ordering: a poll the compiler cannot hoist out of a loop."""

    def codegen(context, builder, signature, args):
        array = context.make_array(signature.args[0])(context, builder, args[0])
        pointer = cgutils.get_item_pointer(context, builder, signature.args[0], array, [args[1]])
        return builder.load_atomic(pointer, "acquire", 8)

    return types.int64(counters, index), codegen


@intrinsic
def _store_release(typingctx, counters, index, value):
    """``counters[index] = value`` with release ordering: what this thread wrote before is seen first."""

    def codegen(context, builder, signature, args):
        array = context.make_array(signature.args[0])(context, builder, args[0])
        pointer = cgutils.get_item_pointer(context, builder, signature.args[0], array, [args[1]])
        value = context.cast(builder, args[2], signature.args[2], types.int64)
        builder.store_atomic(value, pointer, "release", 8)
        return context.get_dummy_value()

    return types.void(counters, index, value), codegen


@intrinsic
def _pause(typingctx):
    """The processor's spin-wait hint (none off x86)."""

    def codegen(context, builder, signature, args):
        if _X86:
            hint = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.VoidType(), []),
                                                  "llvm.x86.sse2.pause")
            builder.call(hint, [])
        return context.get_dummy_value()

    return types.void(), codegen


@intrinsic
def _yield(typingctx):
    """Give the processor to another runnable thread (``sched_yield``; nothing where there is none)."""

    def codegen(context, builder, signature, args):
        if _POSIX:
            call = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.IntType(32), []), "sched_yield")
            builder.call(call, [])
        return context.get_dummy_value()

    return types.void(), codegen


@numba.njit(cache=True, nogil=True)
def rendezvous(sync, thread, parts):
    """Wait until every one of the ``parts`` threads of a :func:`cooperate` call has reached as
    many rendezvous as this one (so what each wrote before is seen by all). Returns True when a
    thread failed: the caller must then return at once."""
    reached = sync[thread * _LINE] + 1
    _store_release(sync, thread * _LINE, reached)
    for other in range(parts):
        polls = 0
        while _load_acquire(sync, other * _LINE) < reached:
            if _load_acquire(sync, ABORT) != 0:
                return True
            _pause()
            polls += 1
            if polls == POLLS:
                polls = 0
                _yield()
    return _load_acquire(sync, ABORT) != 0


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


_local = threading.local()


def _own_sync() -> np.ndarray:
    """The calling thread's own rendezvous counters, for the cooperate calls it runs alone."""
    sync = getattr(_local, "sync", None)
    if sync is None:
        sync = _local.sync = np.zeros(ABORT + _LINE, dtype=np.int64)
    return sync


def cooperate(kernel, count: int, *args) -> None:
    """``kernel(start, stop, thread, parts, sync, *args)`` on every thread at once, one contiguous
    range of ``[0, count)`` each (as :func:`split` cuts it); the kernel's passes meet at
    ``rendezvous(sync, thread, parts)`` and return when it says a thread failed."""
    parts = min(_threads if count >= MIN_SPLIT else 1, _MAX_THREADS)
    if parts == 1:
        # alone, on counters of its own and without the lock: a first call, numba compiling the
        # kernel for seconds, then holds up no other thread's kernels (a warm-up's on a thread of
        # its own would otherwise stop the game's frames for as long)
        sync = _own_sync()
        sync[:] = 0
        kernel(0, count, 0, 1, sync, *args)
        return
    with _lock:
        _sync[:] = 0
        _spawn(parts)
        cuts = ranges(count, parts)
        for thread, (worker, (lo, hi)) in enumerate(zip(_workers, cuts[1:]), start=1):
            worker.start(_guarded, (kernel, lo, hi, thread, parts, args))
        lo, hi = cuts[0]
        try:
            _guarded(kernel, lo, hi, 0, parts, args)
        finally:
            for worker in _workers[:parts - 1]:
                worker.wait()


def _guarded(kernel, lo: int, hi: int, thread: int, parts: int, args: tuple) -> None:
    """One thread's share of a cooperate call; a failure tells the others to stop waiting."""
    try:
        kernel(lo, hi, thread, parts, _sync, *args)
    except BaseException:
        _sync[ABORT] = 1
        raise


def ranges(count: int, parts: int) -> list[tuple[int, int]]:
    """``[0, count)`` cut into ``parts`` contiguous ranges, as equal as they come."""
    return [(count * k // parts, count * (k + 1) // parts) for k in range(parts)]


def blocks(count: int, rows: int = BLOCK_ROWS) -> list[tuple[int, int]]:
    """``[0, count)`` cut into ranges of at most ``rows``: a numpy pass over the particles taken a
    block at a time makes temporaries of a block's length, not the particles' (a step's resident
    memory is its heap's high-water mark, and glibc keeps a freed temporary resident)."""
    return [(lo, min(lo + rows, count)) for lo in range(0, count, rows)]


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
