"""What every benchmark suite shares: a progress bar, the results folder, results.json and a
markdown table."""

from __future__ import annotations

import json
import os
import sys
import time

from game.level import write_atomic


class Progress:
    """A one-line progress bar on stderr (plain lines when stderr is not a terminal)."""

    def __init__(self, total: int, title: str, stream=None):
        self.total = max(int(total), 1)
        self.title = title
        self.done = 0
        self.start = time.perf_counter()
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    def step(self, label: str) -> None:
        self.done += 1
        elapsed = time.perf_counter() - self.start
        eta = elapsed / self.done * (self.total - self.done)
        filled = int(30 * self.done / self.total)
        bar = "#" * filled + "-" * (30 - filled)
        line = f"{self.title} [{bar}] {self.done}/{self.total} {elapsed:5.0f}s (eta {eta:4.0f}s) {label}"
        if self.tty:
            self.stream.write("\r" + line[:160].ljust(160))
            if self.done == self.total:
                self.stream.write("\n")
        else:
            self.stream.write(line + "\n")
        self.stream.flush()


def suite_folder(out: str, suite: str) -> str:
    from game.cli import BadInput

    folder = os.path.join(out, suite)
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as err:
        raise BadInput(f"--out: cannot make {folder}: {err.strerror or err}") from None
    return folder


def write_json(path: str, data) -> None:
    write_atomic(path, (json.dumps(data, indent=1, allow_nan=False, default=_plain) + "\n").encode("utf-8"))


def _plain(value):
    try:
        return float(value)
    except (TypeError, ValueError):
        return str(value)


def markdown_table(rows: list[dict], columns: list[tuple[str, str, str]]) -> str:
    """``columns``: (key, heading, format) per column, format like ``.3f`` or ``""`` for str."""
    head = "| " + " | ".join(h for _, h, _ in columns) + " |"
    rule = "| " + " | ".join("---" for _ in columns) + " |"
    lines = [head, rule]
    for row in rows:
        cells = []
        for key, _, fmt in columns:
            value = row.get(key, "")
            if value is None or value == "":
                cells.append("")
            elif fmt and isinstance(value, int | float) and not isinstance(value, bool):
                cells.append(format(value, fmt))
            else:
                cells.append(str(value))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_text(path: str, text: str) -> None:
    write_atomic(path, text.encode("utf-8"))


def machine() -> dict:
    import platform

    from game.threads import threads

    return {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(), "kernel_threads": threads(),
            "python": platform.python_version()}


def pareto(points: list[tuple[float, float]]) -> list[bool]:
    """For each (cost, error): True when no other point is at least as good in both and better in one."""
    front = []
    for k, (c, e) in enumerate(points):
        dominated = any((c2 <= c and e2 <= e) and (c2 < c or e2 < e) for j, (c2, e2) in enumerate(points) if j != k)
        front.append(not dominated)
    return front
