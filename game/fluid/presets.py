"""Named fluid parameter sets and the parameter table of each solver.

Every parameter is dimensionless or in SI units *relative to the particle spacing*, so a level
looks the same at any resolution: the kernel radius is ``kernel_scale * spacing``, viscosity
coefficients are scaled by the spacing inside the solver.

This module is plain Python (no numba, no numpy) so the level loader can validate a level's
``fluid.params`` against it cheaply:

>>> sorted(PRESETS)
['honey', 'water']
>>> resolve_params("clavet", "honey", {"sigma": 0.5})["sigma"]
0.5
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Parameter:
    """One tunable of a solver: its name, meaning, and the closed range a level may set."""

    name: str
    minimum: float
    maximum: float
    meaning: str
    integer: bool = False


_COMMON = (
    Parameter("kernel_scale", 1.2, 4.0, "kernel radius h in particle spacings"),
    Parameter("rest_density", 0.5, 2.0, "rest density relative to the spacing's square lattice"),
    Parameter("sigma", 0.0, 1.0, "linear viscosity of the pairwise impulses, m^2/s scaled by spacing"),
    Parameter("beta", 0.0, 10.0, "quadratic viscosity of the pairwise impulses, dimensionless"),
    Parameter("friction", 0.0, 1.0, "tangential slip lost on contact with a collider per step"),
    Parameter("sleep_speed", 0.0, 1.0, "speed (m/s) under which a settled region may sleep; 0 never"),
    Parameter("substeps", 1, 32, "fluid substeps per simulation step (more when the CFL limit asks)", integer=True),
    Parameter("cfl", 0.05, 1.0, "largest move per substep, in kernel radii"),
    Parameter("xsph", 0.0, 1.0, "XSPH velocity smoothing per substep (damps particle-scale noise)"),
)

SOLVER_PARAMETERS: dict[str, tuple[Parameter, ...]] = {
    # Clavet, Beaudoin & Poulin 2005, double density relaxation (the thesis' method).
    "clavet": _COMMON
    + (
        Parameter("relaxation", 0.05, 1.0, "fraction of the density error a relaxation pass removes"),
        Parameter("pressure_memory", 0.0, 1.0, "fraction of pressure carried to the next step (0: as published)"),
        Parameter("near_stiffness", 0.0, 50.0, "near pressure relative to pressure (anti-clustering)"),
        Parameter("iterations", 1, 50, "most relaxation passes per step", integer=True),
        Parameter("min_iterations", 1, 50, "fewest relaxation passes per step", integer=True),
        Parameter("tolerance", 0.0, 0.1, "mean compression at which a step stops relaxing"),
    ),
    # Macklin & Mueller 2013, position based fluids (docs/solvers.md: what each setting measured).
    "pbf": _COMMON
    + (
        Parameter("iterations", 1, 50, "constraint iterations per step", integer=True),
        Parameter("relaxation", 0.05, 1.0, "factor on each Jacobi multiplier update (stable below about 0.54)"),
        Parameter("cfm", 0.0, 1000.0, "constraint force mixing epsilon times h^2 (softness; the bulk's is 2.4)"),
        Parameter("warm_start", 0.0, 1.0, "share of the last step's multipliers applied before iterating"),
        Parameter("chebyshev", 0.0, 0.999, "spectral radius estimate of the Chebyshev acceleration (0: plain Jacobi)"),
        Parameter("scorr_k", 0.0, 1.0, "artificial pressure strength against clustering (0: off)"),
        Parameter("scorr_n", 1, 8, "artificial pressure exponent", integer=True),
        Parameter("scorr_dq", 0.0, 0.9, "artificial pressure reference distance, in kernel radii"),
        Parameter("vorticity", 0.0, 1.0, "vorticity confinement strength (0: off)"),
    ),
    # FLIP / PIC on a MAC grid with a pressure solve (game/fluid/flip.py); no neighbour pairs, so
    # no kernel of its own: the cell is kernel_scale spacings wide and the CFL limit counts cells
    "flip": (
        Parameter("kernel_scale", 1.2, 4.0, "grid cell width in particle spacings"),
        Parameter("friction", 0.0, 1.0, "tangential slip lost on contact with a collider per step"),
        Parameter("sleep_speed", 0.0, 1.0, "speed (m/s) under which a settled region may sleep; 0 never"),
        Parameter("substeps", 1, 32, "fluid substeps per simulation step (more when the CFL limit asks)", integer=True),
        Parameter("cfl", 0.05, 3.0, "largest move per substep, in cells"),
        Parameter("flip", 0.0, 1.0, "share of FLIP (a particle keeps its velocity plus the grid's change) over PIC"),
        Parameter("flip_slow", 0.0, 1.0, "share of FLIP for a particle where the field is slower than slow_speed"),
        Parameter("slow_speed", 0.0, 100.0, "below this speed of the field (m/s) a particle's FLIP share is flip_slow"),
        Parameter("ahead_speed", 0.0, 1000.0, "a particle takes its PIC share where its move ends when the field is "
                  "faster there than where it starts and faster than this (m/s)"),
        Parameter("volume_correction", 0.0, 1.0, "share of a cell's surplus (inner cells: lack) undone a substep"),
        Parameter("iterations", 1, 1000, "most conjugate gradient iterations of the pressure solve", integer=True),
        Parameter("tolerance", 0.0, 0.1, "relative residual at which the pressure solve stops"),
        Parameter("separation", 0, 8, "pressure solves again with the cells left under tension opened to the air",
                  integer=True),
        Parameter("min_gap", 0.0, 0.5, "particles nearer each other than this (in spacings) are pushed apart to half a "
                  "spacing (0: never)"),
    ),
}

SOLVERS = tuple(SOLVER_PARAMETERS)

PRESETS: dict[str, dict[str, dict[str, float]]] = {
    "water": {
        "clavet": {
            "kernel_scale": 2.5,
            "rest_density": 1.0,
            "sigma": 0.0,
            "beta": 0.1,
            "friction": 0.1,
            "sleep_speed": 0.03,
            "substeps": 4,
            "cfl": 0.4,
            "xsph": 0.0,
            "relaxation": 0.3,
            "pressure_memory": 0.0,
            "near_stiffness": 0.0,
            "iterations": 2,
            "min_iterations": 1,
            "tolerance": 0.0,
        },
        "pbf": {
            "kernel_scale": 2.5,
            "rest_density": 1.0,
            "sigma": 0.0,
            "beta": 0.1,
            "friction": 0.1,
            "sleep_speed": 0.03,
            "substeps": 4,
            "cfl": 0.4,
            "iterations": 2,
            "relaxation": 0.5,
            "cfm": 0.0,
            "warm_start": 0.5,
            "chebyshev": 0.0,
            "scorr_k": 0.0,
            "scorr_n": 4,
            "scorr_dq": 0.2,
            "xsph": 0.01,
            "vorticity": 0.0,
        },
        "flip": {
            "kernel_scale": 2.0,
            "friction": 0.1,
            "sleep_speed": 0.03,
            "substeps": 1,
            "cfl": 2.0,
            "flip": 0.8,
            "flip_slow": 0.7,
            "slow_speed": 0.5,
            "ahead_speed": 1.75,
            "volume_correction": 0.5,
            "iterations": 200,
            "tolerance": 3e-6,
            "separation": 2,
            "min_gap": 0.1,
        },
    },
    "honey": {
        "clavet": {
            "kernel_scale": 2.5,
            "rest_density": 1.0,
            "sigma": 1.0,
            "beta": 4.0,
            "friction": 0.6,
            "sleep_speed": 0.03,
            "substeps": 4,
            "cfl": 0.4,
            "xsph": 0.0,
            "relaxation": 0.3,
            "pressure_memory": 0.0,
            "near_stiffness": 0.0,
            "iterations": 2,
            "min_iterations": 1,
            "tolerance": 0.0,
        },
        "pbf": {
            "kernel_scale": 2.5,
            "rest_density": 1.0,
            "sigma": 1.0,
            "beta": 4.0,
            "friction": 0.6,
            "sleep_speed": 0.03,
            "substeps": 4,
            "cfl": 0.4,
            "iterations": 2,
            "relaxation": 0.5,
            "cfm": 0.0,
            "warm_start": 0.5,
            "chebyshev": 0.0,
            "scorr_k": 0.0,
            "scorr_n": 4,
            "scorr_dq": 0.2,
            "xsph": 0.2,
            "vorticity": 0.0,
        },
    },
}


def parameter_table(solver: str) -> dict[str, Parameter]:
    """The parameters ``solver`` accepts, by name (KeyError for an unknown solver)."""
    return {p.name: p for p in SOLVER_PARAMETERS[solver]}


def resolve_params(solver: str, preset: str, overrides: dict[str, float] | None = None) -> dict[str, float]:
    """The preset's values for ``solver`` with ``overrides`` applied (names already validated)."""
    values = dict(PRESETS[preset][solver])
    for name, value in (overrides or {}).items():
        values[name] = value
    table = parameter_table(solver)
    for name in values:
        if table[name].integer:
            values[name] = int(values[name])
    return values
