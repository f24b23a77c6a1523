"""``splashbox play``, ``edit`` and ``render`` (CONTRACT.md section 1): the commands that use OpenGL.

Bad input (a missing or invalid level or replay, an output folder that does not exist) raises
game.cli.BadInput or game.level.LevelError before any window opens, so it is reported as one
line with exit code 2. arcade is imported only inside these functions: ``render`` sets
``ARCADE_HEADLESS=1`` first, so it never needs a display.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from game.cli import BadInput, compile_notice

WINDOW_SIZE = (1280, 720)
MIN_WINDOW_SIZE = (480, 320)
MAX_PICTURE_PX = 8192
MIN_PICTURE_PX = 16
FRAME_SECONDS = 1.0 / 60.0  # game time of one --frames frame
DEFAULT_MSAA = 4


def _has_display() -> bool:
    if os.environ.get("ARCADE_HEADLESS"):
        return True
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def _msaa_samples() -> int:
    """Multisampling of the window: ``SPLASHBOX_MSAA`` (default 4; 0 turns it off, which halves
    the drawing time of a software renderer such as llvmpipe)."""
    text = os.environ.get("SPLASHBOX_MSAA", str(DEFAULT_MSAA))
    try:
        samples = int(text)
    except ValueError:
        raise BadInput(f"SPLASHBOX_MSAA: must be a whole number of samples (0, 2, 4, 8), got {text!r}") from None
    if samples < 0 or samples > 16:
        raise BadInput(f"SPLASHBOX_MSAA: must be from 0 to 16 samples, got {samples}")
    return samples


def _open_window(title: str, samples: int):
    import arcade

    headless = bool(os.environ.get("ARCADE_HEADLESS"))
    window = arcade.Window(*WINDOW_SIZE, title, resizable=not headless, visible=not headless,
                           antialiasing=samples > 0, samples=max(samples, 1))
    if not headless:
        window.set_minimum_size(*MIN_WINDOW_SIZE)
    return window


def _campaign_and_level(level_arg):
    from game.app.campaign import campaign_paths, default_levels_folder
    from game.level import load_level

    campaign = campaign_paths()
    if level_arg is None:
        if not campaign:
            raise BadInput(f"{default_levels_folder()}: no level files (*.json) to play")
        return campaign, None, None
    path = Path(level_arg)
    level = load_level(path)
    if path.resolve() in [p.resolve() for p in campaign]:
        path = next(p for p in campaign if p.resolve() == path.resolve())
    return campaign, path, level


def play(args) -> int:
    """Open the game: the level list, or straight into LEVEL, or watching a replay."""
    from game.app.campaign import Progress

    replay = None
    if args.replay and args.level:
        raise BadInput("play: give a LEVEL or --replay FILE, not both (a replay names its level)")
    if args.replay:
        from game.app.campaign import campaign_paths
        from game.replay import load_replay, open_level, resolve_level

        replay = load_replay(args.replay)
        level, changed = open_level(replay)
        path = Path(resolve_level(replay))
        campaign = campaign_paths()
        if changed:
            print(f"warning: {args.replay}: the level changed since this replay was recorded; "
                  "it may play out differently", file=sys.stderr)
    else:
        campaign, path, level = _campaign_and_level(args.level)
    frames = getattr(args, "frames", None)
    samples = _msaa_samples()
    if not _has_display():
        print("error: play: no display to open the window on (DISPLAY is not set); "
              "`splashbox render` draws a level without one", file=sys.stderr)
        return 1

    if level is not None:
        solvers = [level.fluid.solver]
    else:  # the level list: its levels' most used solver first (the list opens once it is ready)
        from game.app.campaign import load_campaign
        from game.app.preparation import solver_order

        solvers = solver_order([entry.solver for entry in load_campaign(campaign)])
    preparation = None
    if frames:
        # a benchmark of the game loop: the kernels are ready before its first frame
        from game.sim import warm_up

        warm_up(solvers, notice=compile_notice)
    else:
        from game.app.preparation import Preparation

        # the kernels compile (or load) from now on, before arcade is imported: while it loads, and
        # while the window opens and shows the wait
        preparation = Preparation(solvers, notice=compile_notice)
    try:
        window = _open_window("Splashbox", samples)
    except Exception as err:  # no OpenGL: pyglet and arcade raise several kinds
        print(f"error: play: cannot open an OpenGL window: {err}", file=sys.stderr)
        return 1

    from game.app.play_view import PlayView
    from game.app.select_view import LevelSelectView

    progress = Progress()

    def first_view():
        if path is None:
            return LevelSelectView(campaign, progress, window=window)
        return PlayView(path, level=level, campaign=campaign, progress=progress, replay=replay, window=window)

    if frames:
        return _run_frames(window, first_view(), int(frames), samples)
    import arcade

    from game.app.loading import LoadingView

    what = "the levels" if path is None else repr(level.name or path.stem)
    arcade.run(LoadingView(preparation, first_view, what=what, solver=solvers[0], window=window))
    return 0


def _run_frames(window, view, frames: int, samples: int) -> int:
    """Run ``frames`` frames of 1/60 s of game time each, as fast as they can be computed, then
    print where the time went and quit: a benchmark of the real game loop.

    Every frame takes all its steps (no time budget), so "update" is the simulation's cost of
    1/60 s; "draw" includes the wait for the GPU (``ctx.finish``), so it is what drawing costs
    even with a software renderer.
    """
    window.show_view(view)
    if hasattr(view, "step_budget"):
        view.step_budget = None
    sim_seconds = draw_seconds = 0.0
    start = time.perf_counter()
    for _ in range(frames):
        active = window.current_view
        t0 = time.perf_counter()
        active.on_update(FRAME_SECONDS)
        t1 = time.perf_counter()
        active.on_draw()
        window.ctx.finish()
        t2 = time.perf_counter()
        window.flip()
        sim_seconds += t1 - t0
        draw_seconds += t2 - t1
    total = time.perf_counter() - start
    count = getattr(getattr(window.current_view, "sim", None), "particles", None)
    particles = f", {count.count} particles" if count is not None else ""
    renderer = window.ctx.info.RENDERER
    print(f"{frames} frames in {total:.2f} s: {1000 * total / frames:.1f} ms/frame "
          f"(simulation {1000 * sim_seconds / frames:.1f} ms, drawing {1000 * draw_seconds / frames:.1f} ms)"
          f"{particles}; {window.width}x{window.height}, MSAA {samples}, {renderer}")
    window.close()
    return 0


def edit(args) -> int:
    """Open the level editor on LEVEL: a level file, a new level (a ``.json`` path that does not
    exist yet; without LEVEL the first free ``levels/untitled*.json``) or a Tiled map to import."""
    from game.app.campaign import default_levels_folder
    from game.app.editor_model import default_new_path, open_for_editing
    from game.level import LevelError

    path = Path(args.level) if args.level else default_new_path(default_levels_folder())
    if not path.exists():
        if path.suffix.lower() == ".tmx":
            raise LevelError(str(path), "", "no such file")
        if path.suffix.lower() != ".json":
            raise BadInput(f"{path}: a new level's file name must end in .json")
        folder = path.parent if str(path.parent) else Path(".")
        if not folder.is_dir():
            raise BadInput(f"{path}: no such folder {str(folder)!r} to save the new level in")
    opened = open_for_editing(path)
    if opened.imported:
        print(f"{opened.source}: imported; Ctrl+S saves the level as {opened.save_path}")
        for note in opened.notes:
            print(f"note: {note}")
    samples = _msaa_samples()
    if os.environ.get("ARCADE_HEADLESS"):
        print("error: edit: the editor needs a window on a display, and ARCADE_HEADLESS is set",
              file=sys.stderr)
        return 1
    if not _has_display():
        print("error: edit: no display to open the window on (DISPLAY is not set)", file=sys.stderr)
        return 1

    from game.app.preparation import Preparation, solver_order

    # the kernels compile (or load) in the background while the window opens and the level is
    # edited, its own solver's first (F5 waits for that one), then the other particle solver (the
    # level's solver may be changed; the grid solver's when F5 asks for it), in helper processes
    # (the editor is in use meanwhile)
    preparation = Preparation(solver_order([opened.level.fluid.solver]), notice=compile_notice, elsewhere=True)
    try:
        window = _open_window("Splashbox editor", samples)
    except Exception as err:  # no OpenGL: pyglet and arcade raise several kinds
        print(f"error: edit: cannot open an OpenGL window: {err}", file=sys.stderr)
        return 1
    import arcade

    from game.app.editor import EditorView

    view = EditorView(opened, window=window, preparation=preparation)
    try:
        arcade.run(view)
    except BaseException:
        if view.dirty:  # keep the work: the autosave is offered back when the editor reopens
            view.write_autosave()
        raise
    return 0


def _picture_size(value, name: str) -> int:
    size = int(round(value))
    if not MIN_PICTURE_PX <= size <= MAX_PICTURE_PX:
        raise BadInput(f"{name}: must be from {MIN_PICTURE_PX} to {MAX_PICTURE_PX} pixels, got {value:g}")
    return size


def render(args) -> int:
    """Run LEVEL headless for ``--seconds`` and write its last frame to ``-o`` as a PNG."""
    from game.level import load_level, write_atomic

    level = load_level(args.level)
    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise BadInput(f"{args.out}: -o: the picture is written as PNG, so its name must end in .png")
    folder = out.parent if str(out.parent) else Path(".")
    if not folder.is_dir():
        raise BadInput(f"{args.out}: -o: no such folder {str(folder)!r}")
    width = _picture_size(args.width, "--width")
    height = _picture_size(args.height, "--height")

    from game.sim import Simulation

    sim = Simulation(level)
    sim.run(args.seconds)

    os.environ["ARCADE_HEADLESS"] = "1"  # before arcade is imported: no display needed
    try:
        from game.render.offscreen import ensure_window

        ensure_window()
    except Exception as err:  # no EGL / OpenGL: pyglet and arcade raise several kinds
        print(f"error: render: cannot make an offscreen OpenGL context: {err}", file=sys.stderr)
        return 1
    from game.render.offscreen import png_bytes, render_image

    image = render_image(sim, (width, height), look=args.look)
    write_atomic(out, png_bytes(image))
    print(f"{out}: {width}x{height}, {sim.particles.count} particles at t = {sim.time:.2f} s")
    return 0
