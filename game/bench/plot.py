"""Small PNG charts for the benchmark reports, drawn with Pillow (already installed with arcade).

Only what the reports need: lines and markers on linear or log axes, with a legend, and stacked
bars. Not a plotting library.

>>> import os, tempfile
>>> chart = Chart("front", "T", "Z")
>>> chart.line("run", [0, 1, 2], [1.0, 1.5, 2.5])
>>> chart.points("experiment", [0.8, 2.0], [1.2, 2.3])
>>> path = os.path.join(tempfile.mkdtemp(), "front.png")
>>> chart.save(path); os.path.getsize(path) > 1000
True
"""

from __future__ import annotations

import math
import os

from PIL import Image, ImageDraw, ImageFont

PALETTE = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
           (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]
WIDTH, HEIGHT = 900, 560
LEFT, RIGHT, TOP, BOTTOM = 80, 220, 40, 60


def _ticks(lo: float, hi: float, log: bool) -> list[float]:
    """Tick values within [lo, hi]: on a log axis the powers of ten, or 1-2-5 steps, or every
    digit, whichever first shows three; an axis narrower than that gets the linear axis' ticks.

    >>> _ticks(8.0, 400.0, True)
    [10.0, 20.0, 50.0, 100.0, 200.0]
    >>> [round(t, 6) for t in _ticks(1.3, 2.6, True)]
    [1.4, 1.6, 1.8, 2.0, 2.2, 2.4, 2.6]
    """
    if log:
        first, last = math.floor(math.log10(lo)), math.ceil(math.log10(hi))
        for mantissas in ((1,), (1, 2, 5), range(1, 10)):
            ticks = [m * 10.0**e for e in range(first, last + 1) for m in mantissas if lo <= m * 10.0**e <= hi]
            if len(ticks) >= 3:
                return ticks
        return _ticks(lo, hi, False)
    span = hi - lo
    step = 10 ** math.floor(math.log10(span / 5)) if span > 0 else 1.0
    for m in (1, 2, 5, 10):
        if span / (step * m) <= 7:
            step *= m
            break
    start = math.ceil(lo / step) * step
    return [start + k * step for k in range(int((hi - start) / step + 1e-9) + 1)]


def _label(v: float) -> str:
    if v == 0:
        return "0"
    if abs(v) >= 1e4 or abs(v) < 1e-2:
        return f"{v:.0e}"
    return f"{v:g}"


class Chart:
    """A line / scatter chart; ``logx`` / ``logy`` for log axes."""

    def __init__(self, title: str, xlabel: str, ylabel: str, *, logx: bool = False, logy: bool = False):
        self.title, self.xlabel, self.ylabel = title, xlabel, ylabel
        self.logx, self.logy = logx, logy
        self.series: list[tuple[str, list[float], list[float], str]] = []

    def line(self, label: str, xs, ys) -> None:
        self.series.append((label, [float(x) for x in xs], [float(y) for y in ys], "line"))

    def points(self, label: str, xs, ys, *, ring: bool = False) -> None:
        self.series.append((label, [float(x) for x in xs], [float(y) for y in ys], "ring" if ring else "dot"))

    def _finite(self, v: float, log: bool) -> bool:
        return math.isfinite(v) and (v > 0 or not log)

    def save(self, path: str) -> None:
        xs = [x for _, sx, sy, _ in self.series for x, y in zip(sx, sy)
              if self._finite(x, self.logx) and self._finite(y, self.logy)]
        ys = [y for _, sx, sy, _ in self.series for x, y in zip(sx, sy)
              if self._finite(x, self.logx) and self._finite(y, self.logy)]
        image = Image.new("RGB", (WIDTH, HEIGHT), "white")
        draw = ImageDraw.Draw(image)
        font = ImageFont.load_default()
        draw.text((LEFT, 10), self.title, fill="black", font=font)
        if not xs:
            draw.text((LEFT, HEIGHT // 2), "no finite data", fill="black", font=font)
            _write(image, path)
            return
        x0, x1 = min(xs), max(xs)
        y0, y1 = min(ys), max(ys)
        if not self.logy and y0 > 0 and y0 < 0.5 * y1:
            y0 = 0.0
        x0, x1 = _pad(x0, x1, self.logx)
        y0, y1 = _pad(y0, y1, self.logy)

        def px(x):
            if self.logx:
                share = (math.log10(x) - math.log10(x0)) / (math.log10(x1) - math.log10(x0))
                return LEFT + share * (WIDTH - LEFT - RIGHT)
            return LEFT + (x - x0) / (x1 - x0) * (WIDTH - LEFT - RIGHT)

        def py(y):
            if self.logy:
                share = (math.log10(y) - math.log10(y0)) / (math.log10(y1) - math.log10(y0))
                return HEIGHT - BOTTOM - share * (HEIGHT - TOP - BOTTOM)
            return HEIGHT - BOTTOM - (y - y0) / (y1 - y0) * (HEIGHT - TOP - BOTTOM)

        draw.rectangle([LEFT, TOP, WIDTH - RIGHT, HEIGHT - BOTTOM], outline="black")
        for t in _ticks(x0, x1, self.logx):
            draw.line([px(t), HEIGHT - BOTTOM, px(t), HEIGHT - BOTTOM + 5], fill="black")
            draw.line([px(t), TOP, px(t), HEIGHT - BOTTOM], fill=(230, 230, 230))
            draw.text((px(t) - 12, HEIGHT - BOTTOM + 8), _label(t), fill="black", font=font)
        for t in _ticks(y0, y1, self.logy):
            draw.line([LEFT - 5, py(t), LEFT, py(t)], fill="black")
            draw.line([LEFT, py(t), WIDTH - RIGHT, py(t)], fill=(230, 230, 230))
            draw.text((8, py(t) - 6), _label(t), fill="black", font=font)
        draw.rectangle([LEFT, TOP, WIDTH - RIGHT, HEIGHT - BOTTOM], outline="black")
        draw.text(((LEFT + WIDTH - RIGHT) // 2 - 20, HEIGHT - 25), self.xlabel, fill="black", font=font)
        draw.text((8, TOP - 22), self.ylabel, fill="black", font=font)
        for n, (label, sx, sy, style) in enumerate(self.series):
            colour = PALETTE[n % len(PALETTE)]
            pts = [(px(x), py(y)) for x, y in zip(sx, sy) if self._finite(x, self.logx) and self._finite(y, self.logy)]
            if style == "line" and len(pts) > 1:
                draw.line(pts, fill=colour, width=2)
            for x, y in pts if style != "line" else []:
                if style == "ring":
                    draw.ellipse([x - 7, y - 7, x + 7, y + 7], outline=colour, width=2)
                else:
                    draw.ellipse([x - 4, y - 4, x + 4, y + 4], fill=colour)
            ly = TOP + 8 + 16 * n
            draw.rectangle([WIDTH - RIGHT + 12, ly, WIDTH - RIGHT + 24, ly + 10], fill=colour)
            draw.text((WIDTH - RIGHT + 30, ly - 2), label[:30], fill="black", font=font)
        _write(image, path)


def stacked_bars(path: str, title: str, ylabel: str, labels: list[str], parts: dict[str, list[float]]) -> None:
    """One bar per label, split into the named parts (e.g. the phases of a step)."""
    image = Image.new("RGB", (WIDTH, HEIGHT), "white")
    draw = ImageDraw.Draw(image)
    font = ImageFont.load_default()
    draw.text((LEFT, 10), title, fill="black", font=font)
    totals = [sum(values[k] for values in parts.values()) for k in range(len(labels))]
    top = max(totals, default=1.0) * 1.1 or 1.0
    plot_w = WIDTH - LEFT - RIGHT
    plot_h = HEIGHT - TOP - BOTTOM
    draw.rectangle([LEFT, TOP, WIDTH - RIGHT, HEIGHT - BOTTOM], outline="black")
    for t in _ticks(0.0, top, False):
        y = HEIGHT - BOTTOM - t / top * plot_h
        draw.line([LEFT, y, WIDTH - RIGHT, y], fill=(230, 230, 230))
        draw.text((8, y - 6), _label(t), fill="black", font=font)
    draw.text((8, TOP - 22), ylabel, fill="black", font=font)
    slot = plot_w / max(len(labels), 1)
    for k, label in enumerate(labels):
        base = 0.0
        x = LEFT + k * slot + slot * 0.2
        for n, values in enumerate(parts.values()):
            v = values[k]
            y_lo = HEIGHT - BOTTOM - base / top * plot_h
            y_hi = HEIGHT - BOTTOM - (base + v) / top * plot_h
            draw.rectangle([x, y_hi, x + slot * 0.6, y_lo], fill=PALETTE[n % len(PALETTE)])
            base += v
        draw.text((x, HEIGHT - BOTTOM + 8), label[:14], fill="black", font=font)
    for n, name in enumerate(parts):
        ly = TOP + 8 + 16 * n
        draw.rectangle([WIDTH - RIGHT + 12, ly, WIDTH - RIGHT + 24, ly + 10], fill=PALETTE[n % len(PALETTE)])
        draw.text((WIDTH - RIGHT + 30, ly - 2), name[:30], fill="black", font=font)
    _write(image, path)


def _pad(lo: float, hi: float, log: bool) -> tuple[float, float]:
    if log:
        if hi <= lo:
            return lo / 2, hi * 2
        return lo / 1.2, hi * 1.2
    if hi <= lo:
        return lo - 1.0, hi + 1.0
    pad = 0.05 * (hi - lo)
    return lo - pad, hi + pad


def _write(image: Image.Image, path: str) -> None:
    import io

    from game.level import write_atomic

    buffer = io.BytesIO()
    image.save(buffer, format="PNG")
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    write_atomic(path, buffer.getvalue())
