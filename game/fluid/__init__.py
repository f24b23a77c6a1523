"""The particle fluid: struct-of-arrays state, a uniform neighbour grid and the solvers.

Imports neither pymunk nor arcade: boundaries reach the solvers as per-particle contact
arrays filled by :mod:`game.physics.sweep`.
"""
