"""The accuracy cases' measurements: each reduces particle positions (and bodies) to the number
REFERENCE_DATA.md compares with experiment or physical law. Pure functions of arrays, so the tests
can check each on synthetic data with a known answer.
"""

from __future__ import annotations

import math

import numpy as np

G = 9.81

# Martin & Moyce 1952, n^2 = 2 (T, Z)
MARTIN_MOYCE_SMALL = np.array([  # a = 1.125 in: the series the error is taken against
    (0.849, 1.245), (1.212, 1.443), (1.602, 1.884), (2.283, 2.689), (2.950, 3.728), (3.598, 4.528),
    (3.905, 4.999), (4.592, 5.841), (4.961, 6.271), (5.316, 6.717),
])
MARTIN_MOYCE_LARGE = np.array([  # a = 2.25 in
    (0.832, 1.217), (1.219, 1.474), (1.997, 2.292), (2.547, 2.995), (3.345, 4.134), (4.034, 4.944),
    (4.418, 5.881), (5.091, 6.980), (5.685, 7.945), (6.306, 8.966), (6.822, 9.986), (7.439, 10.963),
    (8.031, 11.977), (8.633, 13.005),
])
KOSHIZUKA_OKA = np.array([
    (0.0, 1.000), (0.381, 1.111), (0.769, 1.252), (1.153, 1.505), (1.537, 1.892), (1.935, 2.241),
    (2.323, 2.615), (2.719, 3.003), (3.096, 3.624),
])
FRONT_T_MAX = 3.0


def surge_front(position: np.ndarray, spacing: float) -> float:
    """The leading edge at the floor: largest x of the particles in the lowest two rows, plus the
    half spacing each particle stands for."""
    if len(position) == 0:
        return 0.0
    low = position[:, 1] < 2.0 * spacing
    if not np.any(low):
        return 0.0
    return float(np.max(position[low, 0]) + 0.5 * spacing)


def front_error(times, fronts, a: float, g: float = G) -> tuple[float, np.ndarray, np.ndarray]:
    """Mean relative error of Z = z / a against Martin & Moyce (a = 1.125 in) for T <= 3.

    Returns (error, T, Z) of the run, non-dimensionalised with T = t sqrt(2 g / a).
    """
    t = np.asarray(times, dtype=float)
    z = np.asarray(fronts, dtype=float) / a
    T = t * math.sqrt(2.0 * g / a)
    ref = MARTIN_MOYCE_SMALL[MARTIN_MOYCE_SMALL[:, 0] <= FRONT_T_MAX]
    if len(T) < 2 or T[-1] < ref[-1, 0]:
        return math.inf, T, z
    simulated = np.interp(ref[:, 0], T, z)
    return float(np.mean(np.abs(simulated - ref[:, 1]) / ref[:, 1])), T, z


def surface_height(position: np.ndarray, spacing: float, x_lo: float = -math.inf, x_hi: float = math.inf,
                   top: int = 8) -> float:
    """Height of the free surface over [x_lo, x_hi]: the mean of the ``top`` highest particles there
    plus half a spacing (a particle stands for a spacing-sized square)."""
    x = position[:, 0]
    inside = position[(x >= x_lo) & (x <= x_hi), 1]
    if len(inside) == 0:
        return 0.0
    k = min(top, len(inside))
    return float(np.mean(np.sort(inside)[-k:]) + 0.5 * spacing)


def uncompressed_height(count: int, spacing: float, width: float) -> float:
    """The depth ``count`` particles of area spacing^2 fill in a basin ``width`` wide."""
    return count * spacing * spacing / width


def volume_drift(times, heights, window: float = 1.0) -> float:
    """Relative drift of a settled pool's volume: its surface height averaged over the last
    ``window`` seconds of the run against the same average over the window that ends at a third of
    the run (by then the collapse that fills the pool has settled; its sloshing is averaged out).
    inf when a window holds no sample."""
    t = np.asarray(times, dtype=float)
    h = np.asarray(heights, dtype=float)
    if len(t) == 0:
        return math.inf
    end = t[-1]
    first = (t > end / 3.0 - window) & (t <= end / 3.0)
    last = t > end - window
    if not first.any() or not last.any():
        return math.inf
    reference = float(np.mean(h[first]))
    return abs(float(np.mean(h[last])) / reference - 1.0) if reference > 0 else math.inf


def jet_speed(position: np.ndarray, velocity: np.ndarray, x_lo: float, x_hi: float, y_lo: float,
              y_hi: float, horizontal: bool = False) -> float:
    """Mean speed of the particles inside the window (the jet just outside an opening); NaN if none.

    With ``horizontal`` only the x component counts: the speed a jet leaves a vertical wall with.
    Once outside, gravity adds a vertical speed that grows with the distance from the wall, which
    the full speed would count as efflux the farther the window is.
    """
    p = position
    inside = (p[:, 0] >= x_lo) & (p[:, 0] <= x_hi) & (p[:, 1] >= y_lo) & (p[:, 1] <= y_hi)
    if not np.any(inside):
        return math.nan
    v = velocity[inside]
    if horizontal:
        return float(np.mean(np.abs(v[:, 0])))
    return float(np.mean(np.hypot(v[:, 0], v[:, 1])))


def torricelli_speed(head: float, g: float = G) -> float:
    return math.sqrt(2.0 * g * max(head, 0.0))


def submerged_fraction(center, angle: float, half: float, water_line: float, samples: int = 60) -> float:
    """Share of a square body's area (side 2 ``half``) below the line y = ``water_line``."""
    c, s = math.cos(angle), math.sin(angle)
    u = (np.arange(samples) + 0.5) / samples * 2 * half - half
    gx, gy = np.meshgrid(u, u)
    y = center[1] + s * gx + c * gy
    return float(np.mean(y < water_line))


def water_line_away_from(position: np.ndarray, spacing: float, bodies_x, clearance: float, top: int = 20) -> float:
    """The free surface measured away from floating bodies (their wakes and menisci excluded)."""
    x = position[:, 0]
    far = np.ones(len(position), dtype=bool)
    for bx in bodies_x:
        far &= np.abs(x - bx) > clearance
    ys = np.sort(position[far, 1])
    if len(ys) == 0:
        return 0.0
    return float(np.mean(ys[-min(top, len(ys)):]) + 0.5 * spacing)
