"""Everything that touches OpenGL (arcade): the camera, the liquid, the scene, offscreen pictures.

Nothing outside ``game.render`` and ``game.app`` imports arcade, so the headless commands run on
machines without OpenGL.
"""
