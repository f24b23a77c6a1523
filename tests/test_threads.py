"""The kernels' thread split: every slot once, errors reach the caller, any thread count."""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import numba as nb
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from game import threads  # noqa: E402


@nb.njit(nogil=True)
def _count_visits(start, stop, visits):
    for i in range(start, stop):
        visits[i] += 1


@nb.njit(nogil=True)
def _fail_beyond(start, stop, limit):
    for i in range(start, stop):
        if i >= limit:
            raise ValueError("slot beyond the limit")


@pytest.fixture
def restore_threads():
    previous = threads.threads()
    yield
    threads.set_threads(previous)


@pytest.mark.parametrize("count", [0, 1, threads.MIN_SPLIT - 1, threads.MIN_SPLIT, 10_007])
@pytest.mark.parametrize("thread_count", [1, 2, 3])
def test_split_visits_every_slot_exactly_once(count, thread_count, restore_threads):
    threads.set_threads(thread_count)
    visits = np.zeros(count + 5, dtype=np.int64)
    threads.split(_count_visits, count, visits)
    assert np.all(visits[:count] == 1)
    assert np.all(visits[count:] == 0)


def test_an_error_in_a_worker_reaches_the_caller_and_the_pool_still_works(restore_threads):
    threads.set_threads(2)
    count = 4 * threads.MIN_SPLIT
    with pytest.raises(ValueError):
        threads.split(_fail_beyond, count, count - 10)  # only the last range, a worker's, fails
    visits = np.zeros(count, dtype=np.int64)
    threads.split(_count_visits, count, visits)
    assert np.all(visits == 1)


@pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork here")
def test_a_forked_child_splits_without_its_parents_workers(restore_threads):
    threads.set_threads(2)
    count = 4 * threads.MIN_SPLIT
    threads.split(_count_visits, count, np.zeros(count, dtype=np.int64))  # the parent's workers run
    pid = os.fork()
    if pid == 0:  # the child: its copy of the pool has no threads behind it
        visits = np.zeros(count, dtype=np.int64)
        threads.split(_count_visits, count, visits)
        os._exit(0 if np.all(visits == 1) else 1)
    deadline = time.monotonic() + 30.0
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() > deadline:  # waiting for a worker the child does not have
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            pytest.fail("the forked child's split never returned")
        time.sleep(0.05)
    assert os.waitstatus_to_exitcode(status) == 0


@nb.njit(nogil=True)
def _smooth_rounds(start, stop, thread, parts, sync, values, scratch, rounds):
    """Each round every slot takes the mean of its two neighbours' values of the round before
    (read across the ranges' edges): wrong as soon as one thread runs ahead of another."""
    n = values.shape[0]
    for _ in range(rounds):
        for i in range(start, stop):
            scratch[i] = 0.5 * (values[(i + n - 1) % n] + values[(i + 1) % n]) + 1.0
        if threads.rendezvous(sync, thread, parts):
            return
        for i in range(start, stop):
            values[i] = scratch[i]
        if threads.rendezvous(sync, thread, parts):
            return


@nb.njit(nogil=True)
def _fail_after_rounds(start, stop, thread, parts, sync, limit, rounds, reached):
    for r in range(rounds):
        if r == 3 and stop > limit:
            raise ValueError("slot beyond the limit")
        if threads.rendezvous(sync, thread, parts):
            return
        reached[thread] = r + 1


def _smooth_serially(values, rounds):
    for _ in range(rounds):
        values = 0.5 * (np.roll(values, 1) + np.roll(values, -1)) + 1.0
    return values


@pytest.mark.parametrize("count", [5, threads.MIN_SPLIT, 10_007])
@pytest.mark.parametrize("thread_count", [1, 2, 3])
def test_cooperating_threads_meet_between_passes(count, thread_count, restore_threads):
    threads.set_threads(thread_count)
    start = np.random.default_rng(count).random(count)
    values = start.copy()
    threads.cooperate(_smooth_rounds, count, values, np.zeros(count), 40)
    assert np.array_equal(values, _smooth_serially(start, 40))
    values = start.copy()  # and again on the same threads: the rendezvous count starts afresh
    threads.cooperate(_smooth_rounds, count, values, np.zeros(count), 7)
    assert np.array_equal(values, _smooth_serially(start, 7))


def test_a_failing_thread_releases_the_others_and_reaches_the_caller(restore_threads):
    threads.set_threads(2)
    count = 4 * threads.MIN_SPLIT
    reached = np.zeros(2, dtype=np.int64)
    with pytest.raises(ValueError):  # only the worker's range fails; the caller's stops waiting for it
        threads.cooperate(_fail_after_rounds, count, count - 10, 10, reached)
    assert reached[0] <= 3
    values = np.ones(count)
    threads.cooperate(_smooth_rounds, count, values, np.zeros(count), 5)
    assert np.array_equal(values, _smooth_serially(np.ones(count), 5))
