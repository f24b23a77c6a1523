"""``arcade.gui``, importable in headless mode too.

With ``ARCADE_HEADLESS=1`` (the tests, offscreen drawing) arcade 3.3 leaves out its controller
support, yet ``arcade.gui`` imports it: ``pyglet.input`` (whose Linux back end needs the X11
window module, absent in headless mode) and ``arcade.ControllerManager``. Where that happens,
this module provides the two first: ``pyglet.input`` with only its platform-independent classes
(``pyglet.input.base``), and a ControllerManager that is never used, because a headless window
has no controllers. With a display nothing is changed.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import types

import arcade
import pyglet


def _headless_stand_ins() -> None:
    if not pyglet.options.headless or "arcade.gui" in sys.modules:
        return
    try:
        importlib.import_module("pyglet.input")
    except Exception:  # the X11 back end cannot load without the X11 window module
        for name in [n for n in sys.modules if n == "pyglet.input" or n.startswith("pyglet.input.")]:
            del sys.modules[name]
        spec = importlib.util.find_spec("pyglet.input")
        stand_in = types.ModuleType("pyglet.input")
        stand_in.__path__ = list(spec.submodule_search_locations or [])
        stand_in.__spec__ = spec
        sys.modules["pyglet.input"] = stand_in
        base = importlib.import_module("pyglet.input.base")
        for name in ("Device", "Control", "RelativeAxis", "AbsoluteAxis", "Button", "Joystick", "AppleRemote",
                     "Tablet", "Controller", "ControllerManager", "DeviceException", "DeviceOpenException",
                     "DeviceExclusiveException"):
            setattr(stand_in, name, getattr(base, name))
    if not hasattr(arcade, "ControllerManager"):
        class ControllerManager:  # a headless window has no controllers to manage
            pass

        arcade.ControllerManager = ControllerManager


_headless_stand_ins()

import arcade.gui as gui  # noqa: E402  (after the stand-ins it needs)

__all__ = ["gui"]
