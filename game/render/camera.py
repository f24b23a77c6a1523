"""The camera: fits a level's world rectangle into a window of any size and aspect (letterbox).

World coordinates are metres with the origin bottom-left and y up, as in the level file; window
coordinates are arcade's, pixels from the bottom-left. The same numbers drive the arcade camera
(colliders, zones), the liquid shaders (an affine map to clip space) and the mouse.

>>> cam = Camera((4.0, 2.0), (820, 460), margin=10, top=40)
>>> cam.scale, cam.origin
(200.0, (10.0, 10.0))
>>> cam.world_to_screen((4.0, 2.0)), cam.screen_to_world((410.0, 210.0))
((810.0, 410.0), (2.0, 1.0))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MARGIN_PX = 12  # free border around the world
HUD_PX = 56  # band at the top kept for the HUD


@dataclass(frozen=True)
class Camera:
    """World rectangle ``(0, 0)``-``world_size`` fitted, centred, into ``window_size``.

    ``margin`` pixels stay free on every side and ``top`` more pixels at the top (the HUD).
    """

    world_size: tuple[float, float]
    window_size: tuple[int, int]
    margin: float = MARGIN_PX
    top: float = HUD_PX

    @property
    def scale(self) -> float:
        """Pixels per metre."""
        ww, wh = self.world_size
        w, h = self.window_size
        free_w = max(w - 2.0 * self.margin, 1.0)
        free_h = max(h - 2.0 * self.margin - self.top, 1.0)
        return min(free_w / ww, free_h / wh)

    @property
    def origin(self) -> tuple[float, float]:
        """Window position of the world's (0, 0)."""
        ww, wh = self.world_size
        w, h = self.window_size
        s = self.scale
        free_h = max(h - 2.0 * self.margin - self.top, 1.0)
        return (0.5 * (w - ww * s), self.margin + 0.5 * (free_h - wh * s))

    def world_to_screen(self, point) -> tuple[float, float]:
        ox, oy = self.origin
        s = self.scale
        return (ox + s * float(point[0]), oy + s * float(point[1]))

    def screen_to_world(self, point) -> tuple[float, float]:
        ox, oy = self.origin
        s = self.scale
        return ((float(point[0]) - ox) / s, (float(point[1]) - oy) / s)

    def project(self, points: np.ndarray) -> np.ndarray:
        """World points (N, 2) to window pixels (N, 2), vectorised."""
        ox, oy = self.origin
        return np.asarray(points, dtype=np.float64) * self.scale + np.array([ox, oy])

    def world_rect(self) -> tuple[float, float, float, float]:
        """The world rectangle on the window: left, bottom, width, height (pixels)."""
        ox, oy = self.origin
        s = self.scale
        return (ox, oy, self.world_size[0] * s, self.world_size[1] * s)

    def visible_world(self) -> tuple[float, float, float, float]:
        """The part of the world the whole window shows: left, right, bottom, top (metres)."""
        w, h = self.window_size
        x0, y0 = self.screen_to_world((0.0, 0.0))
        x1, y1 = self.screen_to_world((w, h))
        return (x0, x1, y0, y1)

    def clip_transform(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """``(scale, offset)`` with ``clip = world * scale + offset`` (OpenGL clip space, -1..1)."""
        w, h = self.window_size
        ox, oy = self.origin
        s = self.scale
        return (2.0 * s / w, 2.0 * s / h), (2.0 * ox / w - 1.0, 2.0 * oy / h - 1.0)

    def contains(self, world_point) -> bool:
        x, y = world_point
        return 0.0 <= x <= self.world_size[0] and 0.0 <= y <= self.world_size[1]
