"""The fixed-step clock: turns the time between frames into whole simulation steps.

The simulation always advances in steps of its own ``dt``, whatever the frame rate: frame times
(scaled by the game speed) pile up in an accumulator and every whole ``dt`` in it is one step. So
the same inputs at the same steps give the same state at 30 or 144 frames per second.

When the simulation cannot keep up (a frame would owe more than ``max_steps`` steps, or the
caller ran out of its time budget), the backlog is dropped instead of carried over: the game runs
slower than real time rather than spending ever longer frames catching up.

>>> clock = StepClock(dt=0.25)
>>> [clock.advance(0.1) for _ in range(6)]
[0, 0, 1, 0, 1, 0]
>>> clock.paused = True
>>> clock.advance(1.0), clock.request_step(), clock.advance(1.0)
(0, None, 1)
"""

from __future__ import annotations

import math

EPSILON = 1e-9  # in steps: 144 frames of 1/144 s are one second, not 0.99999 of it
MAX_FRAME_SECONDS = 0.25  # a longer frame (a dragged window, a breakpoint) counts as this


class StepClock:
    """How many fixed steps of ``dt`` each frame owes; pause, single step and speed."""

    def __init__(self, dt: float, max_steps: int | None = None):
        self.dt = float(dt)
        # by default at most 1/15 s of simulated time per frame
        self.max_steps = max_steps if max_steps is not None else max(1, int(round(1.0 / (15.0 * self.dt))))
        self.speed = 1.0
        self.paused = False
        self.accumulator = 0.0
        self.behind = False  # the last frame dropped steps: the game runs slower than real time
        self.dropped_steps = 0
        self._single_steps = 0

    def advance(self, frame_seconds: float) -> int:
        """The number of steps to take for a frame that took ``frame_seconds``."""
        if self.paused:
            steps, self._single_steps = self._single_steps, 0
            return steps
        self.accumulator += min(max(frame_seconds, 0.0), MAX_FRAME_SECONDS) * self.speed
        steps = int(math.floor(self.accumulator / self.dt + EPSILON))
        self.behind = False
        if steps > self.max_steps:
            self.drop(steps - self.max_steps)
            steps = self.max_steps
            self.accumulator = 0.0
        else:
            self.accumulator = max(self.accumulator - steps * self.dt, 0.0)
        return steps

    def drop(self, steps: int) -> None:
        """Forget ``steps`` owed steps (the caller could not take them in time)."""
        if steps > 0:
            self.behind = True
            self.dropped_steps += steps
            self.accumulator = 0.0

    def request_step(self) -> None:
        """While paused, take one step at the next frame."""
        if self.paused:
            self._single_steps += 1

    def toggle_pause(self) -> None:
        self.paused = not self.paused
        self.accumulator = 0.0
        self._single_steps = 0
