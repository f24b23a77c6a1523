"""The ``splashbox`` command line (CONTRACT.md section 1): parse, call, print.

Exit codes: 0 success, 2 bad input (one line ``error: <file>: <field>: <what>`` on stderr),
1 internal failure.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

MAX_RUN_STEPS = 10_000_000  # steps one `run` may take: --seconds / --dt beyond it is refused


class BadInput(Exception):
    """A bad option or file: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as for every other bad input
        raise BadInput(f"{self.prog}: {message}")


def _positive(name):
    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: not a number: {text!r}") from None
        if not math.isfinite(value) or value <= 0:
            raise argparse.ArgumentTypeError(f"{name}: must be a finite number > 0, got {text}")
        return value

    return parse


def finite_or_none(value):
    """``value`` with every float that is not finite (NaN, infinities) replaced by None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_or_none(v) for v in value]
    return value


def json_line(data) -> str:
    """``data`` as one line of strict JSON: a number that is not finite is written as null (bare
    NaN and Infinity are not JSON)."""
    return json.dumps(finite_or_none(data), allow_nan=False)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="splashbox", description="Splashbox: 2-D water with rigid bodies.")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    sub.required = True

    run = sub.add_parser("run", help="run a level headless and print a summary")
    run.add_argument("level")
    run.add_argument("--seconds", type=_positive("--seconds"))
    run.add_argument("--solver")
    run.add_argument("--dt", type=_positive("--dt"))
    run.add_argument("--spacing", type=_positive("--spacing"))
    run.add_argument("--replay")
    run.add_argument("--dump")
    run.add_argument("--dump-every", type=_positive("--dump-every"), default=1.0 / 30.0)
    run.add_argument("--json", action="store_true")
    run.add_argument("--max-particles", type=_positive("--max-particles"), default=200_000)

    replay = sub.add_parser("replay", help="re-run a recorded replay headless")
    replay.add_argument("replay")
    replay.add_argument("--check", action="store_true", help="exit 3 when the outcome differs")
    replay.add_argument("--json", action="store_true")

    play = sub.add_parser("play", help="open the game window")
    play.add_argument("level", nargs="?")
    play.add_argument("--replay", help="watch a recorded replay")
    play.add_argument("--frames", type=_positive("--frames"),
                      help="run this many frames, print the time per frame and quit")

    edit = sub.add_parser("edit", help="open the level editor")
    edit.add_argument("level", nargs="?")

    render = sub.add_parser("render", help="render the last frame of a headless run to a PNG")
    render.add_argument("level")
    render.add_argument("--seconds", type=_positive("--seconds"), default=1.0)
    render.add_argument("-o", "--out", required=True)
    render.add_argument("--width", type=_positive("--width"), default=1280)
    render.add_argument("--height", type=_positive("--height"), default=720)
    render.add_argument("--look", choices=("liquid", "circles"), default="liquid")

    bench = sub.add_parser("bench", help="benchmark suites")
    bench.add_argument("suite", nargs="?", choices=("perf", "accuracy", "stress", "all"), default="all")
    bench.add_argument("--quick", action="store_true")
    bench.add_argument("--out", default="bench-results")
    bench.add_argument("--json", action="store_true")
    return parser


def _load(args):
    """The level with the command line's overrides, validated as a whole."""
    from dataclasses import replace

    from game.fluid.presets import SOLVERS
    from game.level import MAX_DURATION, level_to_dict, load_level, parse_level
    from game.sim import MAX_DT, MIN_DT

    limit = int(args.max_particles)
    level = load_level(args.level, max_particles=limit)
    if args.solver is not None and args.solver not in SOLVERS:
        raise BadInput(f"--solver: unknown solver {args.solver!r}, expected one of {', '.join(SOLVERS)}")
    if args.dt is not None and not MIN_DT <= args.dt <= MAX_DT:
        raise BadInput(f"--dt: must be between {MIN_DT:g} and {MAX_DT:g} s, got {args.dt:g}")
    if args.seconds is not None and args.seconds > MAX_DURATION:
        raise BadInput(f"--seconds: must be at most {MAX_DURATION:g} s (one day), got {args.seconds:g}")
    fluid = level.fluid
    if args.spacing is not None or args.seconds is not None or args.solver is not None:
        # re-validate with the overrides: the particle limit depends on spacing and duration
        changed = replace(
            level,
            fluid=replace(fluid, spacing=args.spacing or fluid.spacing),
            duration=args.seconds or level.duration,
        )
        if args.solver is not None:
            from game.fluid.presets import PRESETS, parameter_table

            if args.solver not in PRESETS[fluid.preset]:
                raise BadInput(f"--solver: the level's {fluid.preset} preset has no values for the {args.solver} "
                               f"solver (it has {', '.join(PRESETS[fluid.preset])})")
            table = parameter_table(args.solver)
            params = tuple((k, v) for k, v in fluid.params if k in table)
            changed = replace(changed, fluid=replace(changed.fluid, solver=args.solver, params=params))
        checked = parse_level(level_to_dict(changed), args.level, max_particles=limit)
        checked = replace(checked, path=level.path)
        level = replace(level, fluid=checked.fluid, duration=checked.duration, path=level.path)
    return level


def _step_count(args, level, dt: float | None) -> int:
    """How many steps the run takes; refused (naming the options) beyond MAX_RUN_STEPS."""
    from game.level import DEFAULT_SECONDS
    from game.sim import DEFAULT_DT

    seconds = args.seconds or level.duration or DEFAULT_SECONDS
    step = dt or DEFAULT_DT
    steps = round(seconds / step)
    if steps > MAX_RUN_STEPS:
        what = "" if args.seconds else " (the level's duration)" if level.duration else " (the default)"
        raise BadInput(f"--seconds/--dt: {seconds:g} s{what} in steps of {step:g} s is {steps:.3g} steps, "
                       f"at most {MAX_RUN_STEPS} (a larger --dt or a shorter --seconds)")
    return steps


def compile_notice(message: str) -> None:
    """Where a command says that the kernels are compiling (stderr: the output stays clean)."""
    print(message, file=sys.stderr, flush=True)


def _command_run(args) -> int:
    from game.sim import Simulation, warm_up

    level = _load(args)
    player = None
    dt = args.dt
    if args.replay:
        from game.replay import Player, load_replay

        replay = load_replay(args.replay)
        player = Player(replay)
        dt = dt or replay.dt  # the inputs are at step numbers of the replay's step
    steps = _step_count(args, level, dt)
    compile_start = time.perf_counter()
    compiled = warm_up([args.solver or level.fluid.solver], notice=compile_notice)
    compile_seconds = time.perf_counter() - compile_start
    sim = Simulation(level, solver=args.solver, dt=dt, spacing=args.spacing)
    recorder = _Dump(sim, args.dump_every) if args.dump else None
    if recorder:
        recorder.capture()
    start = time.perf_counter()
    for _ in range(steps):
        if player:
            player.before_step(sim)
        sim.step()
        if player:
            player.after_step(sim)
        if recorder:
            recorder.maybe_capture()
    wall = time.perf_counter() - start
    summary = sim.summary()
    summary["level"] = args.level
    summary["wall_seconds"] = wall
    summary["ms_per_step"] = wall * 1000.0 / max(sim.step_count, 1)
    summary["compile_seconds"] = compile_seconds
    summary["jit_compiled"] = compiled
    if recorder:
        recorder.write(args.dump)
    if args.json:
        print(json_line(summary))
    else:
        _print_summary(summary)
    return 0


def _print_summary(s: dict) -> None:
    print(f"{s['level']}: {s['solver']}, {s['steps']} steps ({s['sim_seconds']:.2f} s simulated)")
    print(f"  particles {s['particles']} (emitted {s['emitted']}, drained {s['drained']}), "
          f"escaped {s['escaped']}, nan {s['nan']}")
    for g in s["goals"]:
        mark = "met" if g["met"] else "not met"
        print(f"  goal {g['id']}: {g['fraction']:.3f} of {g['target']:.3f} ({mark})")
    for b in s["bodies"]:
        x, y = b["position"]
        print(f"  body {b['id']}: at ({x:.3f}, {y:.3f}), angle {b['angle']:.3f}")
    print(f"  won: {s['won']}")
    print(f"  wall {s['wall_seconds']:.3f} s ({s['ms_per_step']:.3f} ms/step), "
          f"compile {s['compile_seconds']:.2f} s")
    print(f"  state {s['state_hash']}")


class _Dump:
    """Collects the trajectory of CONTRACT.md section 3."""

    def __init__(self, sim, every: float):
        self.sim = sim
        self.every = every
        self.next_time = 0.0
        self.frames = []

    def maybe_capture(self) -> None:
        if self.sim.time + 1e-12 >= self.next_time:
            self.capture()

    def capture(self) -> None:
        import numpy as np

        sim = self.sim
        p = sim.particles
        order = p.by_id()
        bodies = [b.body for b in sim.world.bodies]
        self.frames.append((
            sim.time,
            p.position[: p.count][order].astype(np.float32),
            p.velocity[: p.count][order].astype(np.float32),
            p.ids[: p.count][order].copy(),
            np.array([[b.position.x, b.position.y] for b in bodies], dtype=np.float64).reshape(-1, 2),
            np.array([b.angle for b in bodies], dtype=np.float64),
        ))
        while self.next_time <= sim.time + 1e-12:
            self.next_time += self.every

    def write(self, path: str) -> None:
        import numpy as np

        frames = self.frames
        f = len(frames)
        n = max((len(fr[1]) for fr in frames), default=0)
        positions = np.full((f, n, 2), np.nan, dtype=np.float32)
        velocities = np.full((f, n, 2), np.nan, dtype=np.float32)
        ids = np.full((f, n), -1, dtype=np.int64)
        for k, (_, pos, vel, pid, _, _) in enumerate(frames):
            positions[k, : len(pos)] = pos
            velocities[k, : len(vel)] = vel
            ids[k, : len(pid)] = pid
        body_count = len(self.sim.world.bodies)
        data = {
            "t": np.array([fr[0] for fr in frames], dtype=np.float64),
            "positions": positions,
            "velocities": velocities,
            "ids": ids,
            "body_ids": np.array([b.id for b in self.sim.world.bodies], dtype=str),
            "body_positions": np.stack([fr[4] for fr in frames]) if body_count else np.zeros((f, 0, 2)),
            "body_angles": np.stack([fr[5] for fr in frames]) if body_count else np.zeros((f, 0)),
            "meta": np.array(self.sim.meta()),
        }
        folder = os.path.dirname(os.path.abspath(path))
        tmp = os.path.join(folder, f".{os.path.basename(path)}.{os.getpid()}.tmp.npz")
        try:
            with open(tmp, "wb") as fh:
                np.savez(fh, **data)
            os.replace(tmp, path)
        except OSError as err:
            if os.path.exists(tmp):
                os.remove(tmp)
            raise BadInput(f"{path}: cannot write the dump: {err.strerror or err}") from None


def _command_replay(args) -> int:
    from game.replay import run_replay_command

    return run_replay_command(args)


def _command_app(args) -> int:
    """play, edit and render live in game.app (the only commands that touch OpenGL)."""
    from game.app import commands

    return getattr(commands, args.command)(args)


def _command_bench(args) -> int:
    from game.bench import main as bench_main

    return bench_main(args)


COMMANDS = {"run": _command_run, "replay": _command_replay, "play": _command_app, "edit": _command_app,
            "render": _command_app, "bench": _command_bench}


def main(argv=None) -> int:
    from game.level import LevelError

    try:
        args = build_parser().parse_args(argv)
        code = COMMANDS[args.command](args)
        sys.stdout.flush()  # here, where a closed pipe can still be handled
        return code
    except (BadInput, LevelError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # the reader went away (`splashbox run ... | head`): stop quietly, as a killed pipeline does
        _detach_stdout()
        return 141


def _detach_stdout() -> None:
    """Point stdout at the null device, so the interpreter's last flush finds no closed pipe."""
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, sys.stdout.fileno())
        os.close(null)
    except (OSError, ValueError, AttributeError):
        pass


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
