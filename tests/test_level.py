"""Level files: loading, the errors a level author sees, saving, and round trips."""

from __future__ import annotations

import copy
import doctest
import hashlib
import json
import os
import pickle
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # the package is used from the source tree, not installed
    sys.path.insert(0, str(ROOT))

import game.level  # noqa: E402
from game.level import (  # noqa: E402
    DEFAULT_MAX_PARTICLES,
    FORMAT,
    MAX_FILE_BYTES,
    BlockEmitter,
    Collider,
    Fluid,
    Level,
    LevelError,
    Oscillate,
    Rotate,
    StreamEmitter,
    World,
    Zone,
    block_lattice,
    level_sha256,
    level_to_dict,
    load_level,
    parse_level,
    save_level,
)

BAD_LEVELS = Path(__file__).resolve().parent / "bad_levels"

# file -> (JSON path the error must name, part of the message). The path is "" for problems
# with the file as a whole.
BAD_LEVEL_ERRORS: dict[str, tuple[str, str]] = {
    "bad_format.json": ("format", 'must be "splashbox.level/1"'),
    "block_outside_world.json": ("emitters[0].max", "inside the world"),
    "block_too_small.json": ("emitters[0]", "too small for one particle"),
    "bool_friction.json": ("colliders[0].friction", "must be a number, got true"),
    "bounds_typo.json": ("world.bounds", '"walls"'),
    "box_key_on_circle.json": ("colliders[0].size", "unknown key for a circle collider"),
    "collider_kind_missing.json": ("colliders[0].kind", "required"),
    "concave_dynamic_polygon.json": ("colliders[1].points", "must be convex"),
    "duplicate_collider_ids.json": ("colliders[2].id", 'duplicate id "crate"'),
    "duplicate_goal_ids.json": ("zones[1].id", 'duplicate id "basin"'),
    "duplicate_json_key.json": ("colliders[0].radius", "appears twice"),
    "duration_as_string.json": ("duration", "must be a number"),
    "dynamic_segment.json": ("colliders[0].body", "a segment can only be static"),
    "dynamic_without_density.json": ("colliders[1].density", "required for a dynamic collider"),
    "elasticity_above_one.json": ("colliders[0].elasticity", "must be in [0.0, 1.0], got 1.5"),
    "emitters_not_array.json": ("emitters", "must be an array"),
    "empty_block.json": ("emitters[0].max", "empty rectangle"),
    "empty_file.json": ("", "invalid JSON at line 1, column 1"),
    "goal_without_target.json": ("zones[0].target", "required"),
    "gravity_at_top_level.json": ("gravity", 'belongs inside "world"'),
    "infinite_gravity.json": ("world.gravity[1]", "must be a finite number, got -Infinity"),
    "inverted_goal.json": ("zones[0].max", "inverted rectangle"),
    "kinematic_without_motion.json": ("colliders[0].motion", "required for a kinematic collider"),
    "missing_format.json": ("format", "required"),
    "missing_world_size.json": ("world.size", "required"),
    "motion_on_static.json": ("colliders[0].motion", "only a kinematic collider has a motion"),
    "nan_radius.json": ("colliders[0].radius", "must be a finite number, got NaN"),
    "nan_token_density.json": ("colliders[0].density", "must be a finite number, got NaN"),
    "negative_radius.json": ("colliders[3].radius", "must be > 0, got -0.1"),
    "not_utf8.json": ("", "not UTF-8 text: byte 0xe9 at line 3"),
    "oscillate_zero_period.json": ("colliders[0].motion.period", "must be > 0, got 0"),
    "param_not_whole.json": ("fluid.params.iterations", "must be a whole number, got 2.5"),
    "param_out_of_range.json": ("fluid.params.iterations", "must be in [1, 50], got 100"),
    "replay_as_level.json": ("format", '"splashbox.replay/1" file, not a level'),
    "self_intersecting_polygon.json": ("colliders[0].points", "crosses itself"),
    "size_as_string.json": ("world.size", "must be an array of two numbers"),
    "size_three_numbers.json": ("world.size", "got 3 items"),
    "spacing_too_small.json": ("fluid.spacing", "must be in [0.001, 1.0], got 0.0001"),
    "stream_stop_before_start.json": ("emitters[0].stop", "must be after start"),
    "stream_zero_direction.json": ("emitters[0].direction", "must not be [0, 0]"),
    "too_many_particles.json": (
        "emitters[1]",
        "would create 240000 particles in all, more than the limit of 200000",
    ),
    "top_level_array.json": ("", "the top level must be a JSON object, got an array"),
    "truncated.json": ("", "invalid JSON at line 23, column 16"),
    "unknown_key_raduis.json": ("colliders[2].raduis", 'unknown key (did you mean "radius"?)'),
    "unknown_param.json": ("fluid.params.viscosity", "unknown parameter of the clavet solver"),
    "unknown_preset.json": ("fluid.preset", 'unknown preset "watter"'),
    "unknown_solver.json": ("fluid.solver", 'unknown solver "sph"'),
    "world_too_big.json": ("world.size[0]", "must be > 0 and <= 10000 m"),
    "zero_area_polygon.json": ("colliders[0].points", "zero area"),
}

# The example of CONTRACT.md section 2, plus a fluid override and a rotating paddle.
FULL_LEVEL = {
    "format": "splashbox.level/1",
    "name": "Dam break",
    "description": "Fill the bucket.",
    "duration": 10.0,
    "world": {"size": [4.0, 3.0], "gravity": [0.0, -9.81], "bounds": "closed"},
    "fluid": {
        "preset": "water",
        "spacing": 0.02,
        "solver": "clavet",
        "params": {"sigma": 0.5, "iterations": 3},
    },
    "emitters": [
        {"kind": "block", "min": [0.0, 0.0], "max": [1.0, 2.0]},
        {
            "kind": "stream",
            "position": [0.2, 2.5],
            "direction": [1.0, 0.0],
            "speed": 2.0,
            "width": 0.1,
            "rate": 400,
            "start": 0.0,
            "stop": 5.0,
        },
    ],
    "colliders": [
        {"kind": "segment", "a": [0.0, 1.0], "b": [2.0, 0.5], "radius": 0.01},
        {
            "kind": "box",
            "center": [3.0, 0.5],
            "size": [0.3, 0.3],
            "angle": 0.0,
            "body": "dynamic",
            "density": 500.0,
            "id": "crate",
        },
        {"kind": "circle", "center": [2.0, 2.0], "radius": 0.1, "body": "dynamic", "density": 300.0},
        {"kind": "polygon", "points": [[1, 0], [2, 0], [1.5, 0.4]], "body": "static"},
        {
            "kind": "box",
            "center": [2.0, 0.2],
            "size": [0.6, 0.05],
            "body": "kinematic",
            "motion": {"kind": "oscillate", "axis": [1.0, 0.0], "amplitude": 0.3, "period": 2.0},
        },
        {
            "kind": "box",
            "center": [3.0, 2.0],
            "size": [0.5, 0.04],
            "body": "kinematic",
            "friction": 0.2,
            "elasticity": 0.3,
            "motion": {"kind": "rotate", "speed": -1.5},
        },
    ],
    "zones": [
        {"kind": "goal", "id": "bucket", "min": [3.5, 0.0], "max": [4.0, 0.5], "target": 0.5},
        {"kind": "drain", "min": [3.9, 0.0], "max": [4.0, 0.1]},
    ],
}

MINIMAL = {"format": FORMAT, "world": {"size": [2.0, 1.0]}}


def full_level() -> dict:
    return copy.deepcopy(FULL_LEVEL)


def error_of(data: object, **kwargs: object) -> LevelError:
    with pytest.raises(LevelError) as caught:
        parse_level(data, "test.json", **kwargs)
    return caught.value


def can_make_read_only(directory: Path) -> bool:
    """False where permissions do not stop writes (running as root, some file systems)."""
    os.chmod(directory, stat.S_IRUSR | stat.S_IXUSR)
    try:
        (directory / "probe").write_text("x")
    except PermissionError:
        return True
    (directory / "probe").unlink()
    os.chmod(directory, stat.S_IRWXU)
    return False


# ---------------------------------------------------------------------------------------------
# Malformed files


@pytest.mark.parametrize("name", sorted(BAD_LEVEL_ERRORS))
def test_bad_level_error_names_the_field(name: str) -> None:
    field, fragment = BAD_LEVEL_ERRORS[name]
    path = BAD_LEVELS / name
    with pytest.raises(LevelError) as caught:
        load_level(path)
    err = caught.value
    assert err.file == str(path)
    assert err.field == field
    assert fragment in err.message
    expected = f"{path}: {field}: {err.message}" if field else f"{path}: {err.message}"
    assert str(err) == expected
    assert "\n" not in str(err)


def test_every_bad_level_file_is_in_the_table() -> None:
    on_disk = {p.name for p in BAD_LEVELS.glob("*.json")}
    assert on_disk == set(BAD_LEVEL_ERRORS)
    assert len(on_disk) >= 25


@pytest.mark.skipif(not (ROOT / "game" / "cli.py").exists(), reason="the command line is not there yet")
@pytest.mark.parametrize("name", sorted(BAD_LEVEL_ERRORS))
def test_cli_run_refuses_bad_level_with_one_line(name: str) -> None:
    field, fragment = BAD_LEVEL_ERRORS[name]
    path = BAD_LEVELS / name
    done = subprocess.run(
        [sys.executable, "-m", "game", "run", str(path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("error: ")
    assert name in lines[0]
    assert (field or fragment) in lines[0]
    assert "Traceback" not in done.stderr


def test_missing_file() -> None:
    with pytest.raises(LevelError) as caught:
        load_level("no/such/level.json")
    assert str(caught.value) == "no/such/level.json: no such file"


def test_directory_is_not_a_level(tmp_path: Path) -> None:
    with pytest.raises(LevelError) as caught:
        load_level(tmp_path)
    assert caught.value.field == ""
    assert str(tmp_path) in str(caught.value)


def test_file_over_16_mib_is_refused_without_reading_it(tmp_path: Path) -> None:
    path = tmp_path / "huge.json"
    with open(path, "wb") as handle:
        handle.truncate(20 * 1024 * 1024)  # sparse: quick to make, slow only if read
    started = time.perf_counter()
    with pytest.raises(LevelError) as caught:
        load_level(path)
    assert time.perf_counter() - started < 0.5
    assert "file too large" in caught.value.message
    assert str(MAX_FILE_BYTES) in caught.value.message


def test_deep_nesting_is_one_line_error(tmp_path: Path) -> None:
    path = tmp_path / "deep.json"
    path.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(LevelError) as caught:
        load_level(path)
    assert "nested too deeply" in str(caught.value)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize(
    "text, fragment",
    [
        ('{"format": "splashbox.level/1", "world": {"size": [1' + "0" * 5000 + ", 1]}}", "invalid JSON"),
        ('{"format": "splashbox.level/1", "world": {"size": [1e999, 1]}}', "world.size[0]: must be a finite"),
        (
            '{"format": "splashbox.level/1", "world": {"size": [Infinity, 1]}}',
            "world.size[0]: must be a finite",
        ),
    ],
)
def test_numbers_json_accepts_but_a_level_does_not(tmp_path: Path, text: str, fragment: str) -> None:
    path = tmp_path / "level.json"
    path.write_text(text)
    with pytest.raises(LevelError) as caught:
        load_level(path)
    assert fragment in str(caught.value)


def test_utf8_with_byte_order_mark_loads(tmp_path: Path) -> None:
    path = tmp_path / "bom.json"
    path.write_bytes(b"\xef\xbb\xbf" + json.dumps(MINIMAL | {"name": "Caf\u00e9"}).encode())
    assert load_level(path).name == "Caf\u00e9"


def test_error_message_format_and_pickling() -> None:
    err = LevelError("levels/07.json", "colliders[3].radius", "must be > 0, got -0.1")
    assert str(err) == "levels/07.json: colliders[3].radius: must be > 0, got -0.1"
    assert str(LevelError("a.json", "", "no such file")) == "a.json: no such file"
    again = pickle.loads(pickle.dumps(err))
    assert (again.file, again.field, again.message) == (err.file, err.field, err.message)


def test_odd_key_is_quoted_in_the_path() -> None:
    data = MINIMAL | {"world": {"size": [2.0, 1.0], "gravity y": -9.81}}
    assert error_of(data).field == 'world["gravity y"]'


def test_static_polygon_may_be_concave_but_not_a_moving_one() -> None:
    notch = [[1.0, 0.0], [1.4, 0.0], [1.4, 0.3], [1.2, 0.1], [1.0, 0.3]]
    data = MINIMAL | {"colliders": [{"kind": "polygon", "points": notch}]}
    assert parse_level(data).colliders[0].points[3] == (1.2, 0.1)
    moving = {
        "kind": "polygon",
        "points": notch,
        "body": "kinematic",
        "motion": {"kind": "rotate", "speed": 1.0},
    }
    err = error_of(MINIMAL | {"colliders": [moving]})
    assert err.field == "colliders[0].points"
    assert "a kinematic polygon must be convex" in err.message


def test_polygon_touching_itself_at_a_point_is_refused() -> None:
    # Two triangles sharing the point (1, 1): simple-looking, but the outline crosses there.
    points = [[0, 0], [1, 1], [2, 0], [2, 2], [1, 1], [0, 2]]
    err = error_of(MINIMAL | {"colliders": [{"kind": "polygon", "points": points}]})
    assert err.field == "colliders[0].points"


def test_default_body_id_clashing_with_a_given_id_is_refused() -> None:
    circle = {"kind": "circle", "center": [1.0, 0.5], "radius": 0.1, "body": "dynamic", "density": 500.0}
    data = MINIMAL | {"colliders": [circle | {"id": "body1"}, circle]}
    err = error_of(data)
    assert err.field == "colliders[1]"
    assert 'default id "body1"' in err.message


@given(
    st.recursive(
        st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=8),
        lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
        max_leaves=20,
    )
)
@settings(max_examples=300, deadline=None, database=None)
def test_any_json_value_gives_a_level_or_a_level_error(data: object) -> None:
    try:
        parse_level(data)
    except LevelError as err:
        assert "\n" not in str(err)


def _leaf_paths(value: object, path: tuple = ()) -> list[tuple]:
    if isinstance(value, dict):
        return [p for key, item in value.items() for p in _leaf_paths(item, path + (key,))]
    if isinstance(value, list):
        return [p for i, item in enumerate(value) for p in _leaf_paths(item, path + (i,))] or [path]
    return [path]


LEAVES = _leaf_paths(FULL_LEVEL)


@given(
    st.sampled_from(LEAVES),
    st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=6) | st.just([]) | st.just({}),
)
@settings(max_examples=400, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
def test_one_wrong_value_in_a_good_level_gives_a_level_error(leaf: tuple, value: object) -> None:
    data = full_level()
    holder = data
    for step in leaf[:-1]:
        holder = holder[step]
    holder[leaf[-1]] = value
    try:
        level = parse_level(data)
    except LevelError as err:
        assert err.field, str(err)  # a problem inside a good file always has a place
        return
    assert parse_level(level_to_dict(level)) == level


# ---------------------------------------------------------------------------------------------
# Good levels


def test_full_level_loads_to_the_right_objects(tmp_path: Path) -> None:
    path = tmp_path / "dam.json"
    path.write_text(json.dumps(FULL_LEVEL))
    level = load_level(path)
    assert level.path == str(path)
    assert level.name == "Dam break"
    assert level.description == "Fill the bucket."
    assert level.duration == 10.0
    assert level.world == World(size=(4.0, 3.0), gravity=(0.0, -9.81), bounds="closed")
    assert level.fluid == Fluid("water", 0.02, "clavet", (("iterations", 3), ("sigma", 0.5)))
    assert level.fluid.params_dict() == {"iterations": 3, "sigma": 0.5}
    assert isinstance(level.fluid.params_dict()["iterations"], int)
    assert level.emitters == (
        BlockEmitter(min=(0.0, 0.0), max=(1.0, 2.0)),
        StreamEmitter((0.2, 2.5), (1.0, 0.0), speed=2.0, width=0.1, rate=400.0, start=0.0, stop=5.0),
    )
    assert [e.kind for e in level.emitters] == ["block", "stream"]
    segment, crate, ball, ramp, slider, paddle = level.colliders
    assert segment == Collider("segment", a=(0.0, 1.0), b=(2.0, 0.5), radius=0.01)
    assert crate == Collider(
        "box", body="dynamic", id="crate", density=500.0, center=(3.0, 0.5), size=(0.3, 0.3), angle=0.0
    )
    assert ball == Collider("circle", body="dynamic", density=300.0, center=(2.0, 2.0), radius=0.1)
    assert ramp.points == ((1.0, 0.0), (2.0, 0.0), (1.5, 0.4))
    assert all(isinstance(x, float) for point in ramp.points for x in point)
    assert slider.motion == Oscillate(axis=(1.0, 0.0), amplitude=0.3, period=2.0, phase=0.0)
    assert slider.motion.kind == "oscillate"
    assert paddle.motion == Rotate(speed=-1.5)
    assert (paddle.friction, paddle.elasticity) == (0.2, 0.3)
    assert level.zones == (
        Zone("goal", (3.5, 0.0), (4.0, 0.5), id="bucket", target=0.5),
        Zone("drain", (3.9, 0.0), (4.0, 0.1)),
    )
    assert level.body_ids() == ["crate", "body1", "body2", "body3"]
    assert level.goal_ids() == ["bucket"]


def test_defaults() -> None:
    level = parse_level(
        MINIMAL
        | {
            "colliders": [{"kind": "segment", "a": [0, 0], "b": [1, 0]}],
            "zones": [{"kind": "goal", "min": [0, 0], "max": [1, 1], "target": 1}],
        }
    )
    assert level.world == World(size=(2.0, 1.0), gravity=(0.0, -9.81), bounds="closed")
    assert level.fluid == Fluid(preset="water", spacing=0.02, solver="clavet", params=())
    assert (level.name, level.description, level.duration, level.emitters) == ("", "", None, ())
    segment = level.colliders[0]
    assert (segment.body, segment.id, segment.friction, segment.elasticity) == ("static", None, 0.5, 0.0)
    assert (segment.radius, segment.angle, segment.density, segment.motion) == (0.0, 0.0, None, None)
    assert level.body_ids() == []
    assert level.goal_ids() == ["goal0"]
    assert level.path is None


def test_path_is_not_part_of_equality(tmp_path: Path) -> None:
    path = tmp_path / "a.json"
    path.write_text(json.dumps(MINIMAL))
    assert load_level(path) == parse_level(MINIMAL)


def test_level_built_by_hand_equals_the_loaded_one() -> None:
    by_hand = Level(
        World(size=[2, 1]),
        fluid=Fluid(params={"sigma": 0.5, "beta": 0.2}),
        colliders=[
            Collider("polygon", points=[[0, 0], [1, 0], [0, 1]]),
            Collider("segment", a=[0, 0], b=[1, 1]),
        ],
    )
    assert parse_level(level_to_dict(by_hand)) == by_hand
    assert by_hand.fluid.params == (("beta", 0.2), ("sigma", 0.5))


def test_round_trip_through_dict() -> None:
    level = parse_level(full_level())
    data = level_to_dict(level)
    assert parse_level(data) == level
    assert parse_level(json.loads(json.dumps(data))) == level
    # Per-object defaults stay out of the file.
    assert data["colliders"][0] == {"kind": "segment", "a": [0.0, 1.0], "b": [2.0, 0.5], "radius": 0.01}
    assert "start" not in data["emitters"][1]
    assert "target" not in data["zones"][1]


def test_round_trip_through_a_file(tmp_path: Path) -> None:
    level = parse_level(full_level())
    path = tmp_path / "dam.json"
    save_level(level, path)
    loaded = load_level(path)
    assert loaded == level
    text = path.read_text(encoding="utf-8")
    assert text.endswith("}\n")
    assert '\n  "world": {\n    "size": [4.0, 3.0],' in text
    first = path.read_bytes()
    save_level(loaded, path)
    assert path.read_bytes() == first
    assert [p.name for p in tmp_path.iterdir()] == ["dam.json"]


def test_save_keeps_the_file_mode(tmp_path: Path) -> None:
    path = tmp_path / "a.json"
    path.write_text("{}")
    os.chmod(path, 0o640)
    save_level(parse_level(MINIMAL), path)
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o640


def test_save_into_read_only_directory_keeps_old_file(tmp_path: Path) -> None:
    folder = tmp_path / "levels"
    folder.mkdir()
    path = folder / "a.json"
    save_level(parse_level(MINIMAL), path)
    before = path.read_bytes()
    if not can_make_read_only(folder):
        pytest.skip("permissions do not stop writes here (running as root?)")
    try:
        with pytest.raises(LevelError) as caught:
            save_level(parse_level(full_level()), path)
        assert caught.value.file == str(path)
        assert "cannot write" in caught.value.message
        assert path.read_bytes() == before
        assert [p.name for p in folder.iterdir()] == ["a.json"]
    finally:
        os.chmod(folder, stat.S_IRWXU)


def test_failed_rename_keeps_old_file_and_removes_temporary(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "a.json"
    save_level(parse_level(MINIMAL), path)
    before = path.read_bytes()

    def refuse(source: str, target: str) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(game.level.os, "replace", refuse)
    with pytest.raises(LevelError) as caught:
        save_level(parse_level(full_level()), path)
    assert str(caught.value) == f"{path}: cannot write: No space left on device"
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]


def test_saving_an_invalid_level_writes_nothing(tmp_path: Path) -> None:
    bad = Level(World((2.0, 1.0)), colliders=(Collider("circle", center=(1.0, 0.5), radius=-0.1),))
    new = tmp_path / "new.json"
    with pytest.raises(LevelError) as caught:
        save_level(bad, new)
    assert str(caught.value) == f"{new}: colliders[0].radius: must be > 0, got -0.1"
    assert not new.exists()

    old = tmp_path / "old.json"
    save_level(parse_level(MINIMAL), old)
    before = old.read_bytes()
    not_json = Level(World((2.0, 1.0)), name=object())  # type: ignore[arg-type]
    with pytest.raises(LevelError):
        save_level(not_json, old)
    with pytest.raises(LevelError):
        save_level(Level(World((float("nan"), 1.0))), old)
    assert old.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.json"]


def test_level_sha256(tmp_path: Path) -> None:
    path = tmp_path / "a.json"
    save_level(parse_level(full_level()), path)
    assert level_sha256(path) == hashlib.sha256(path.read_bytes()).hexdigest()
    with pytest.raises(LevelError):
        level_sha256(tmp_path / "missing.json")


# ---------------------------------------------------------------------------------------------
# Particle counts


def test_block_lattice_counts_and_centres() -> None:
    assert block_lattice(BlockEmitter((0.0, 0.0), (1.0, 2.0)), 0.02)[:2] == (50, 100)
    nx, ny, x0, y0 = block_lattice(BlockEmitter((1.0, 0.0), (1.105, 0.05)), 0.02)
    assert (nx, ny) == (5, 2)
    assert x0 == pytest.approx(1.0 + 0.0025 + 0.01)
    assert y0 == pytest.approx(0.005 + 0.01)
    last = x0 + (nx - 1) * 0.02
    assert 1.105 - last == pytest.approx(x0 - 1.0)  # as much room on the right as on the left


def test_block_exactly_one_spacing_wide_holds_one_column() -> None:
    assert block_lattice(BlockEmitter((0.3, 0.0), (0.31, 0.1)), 0.01)[0] == 1
    assert block_lattice(BlockEmitter((0.3, 0.0), (0.3099, 0.1)), 0.01)[0] == 0
    thin = MINIMAL | {
        "fluid": {"spacing": 0.01},
        "emitters": [{"kind": "block", "min": [0.3, 0], "max": [0.3099, 1]}],
    }
    for limit in (DEFAULT_MAX_PARTICLES, None):
        err = error_of(thin, max_particles=limit)
        assert (err.field, err.message[:30]) == ("emitters[0]", "the block is too small for one")


def test_particle_limit_is_configurable() -> None:
    data = full_level()  # 50 * 100 block + 400/s for 5 s
    assert parse_level(data, max_particles=7000).emitters
    err = error_of(data, max_particles=6999)
    assert (
        str(err) == "test.json: emitters[1]: would create 7000 particles in all, more than the limit of 6999"
    )
    err = error_of(data, max_particles=4000)
    assert err.field == "emitters[0]"
    assert parse_level(data, max_particles=None)


def test_stream_count_uses_duration_or_five_seconds() -> None:
    stream = {
        "kind": "stream",
        "position": [1, 0.5],
        "direction": [0, 1],
        "speed": 1,
        "width": 0.1,
        "rate": 100,
    }
    data = MINIMAL | {"emitters": [stream]}
    assert error_of(data, max_particles=499).message.startswith("would create 500 particles")
    assert error_of(data | {"duration": 2.0}, max_particles=199).message.startswith("would create 200 ")
    late = stream | {"start": 3.0, "stop": 4.5}
    assert error_of(data | {"emitters": [late]}, max_particles=149).message.startswith("would create 150 ")
    after_the_end = stream | {"start": 6.0}
    assert parse_level(data | {"emitters": [after_the_end]}, max_particles=0)


def test_huge_stream_rate_is_refused_not_overflowed() -> None:
    stream = {
        "kind": "stream",
        "position": [1, 0.5],
        "direction": [0, 1],
        "speed": 1,
        "width": 0.1,
        "rate": 1e308,
    }
    err = error_of(MINIMAL | {"duration": 1e10, "emitters": [stream]})
    assert err.field == "emitters[0]"
    assert "more than the limit" in err.message


def test_grid_size_is_bounded() -> None:
    data = MINIMAL | {"world": {"size": [10000.0, 10000.0]}, "fluid": {"spacing": 1.0}}
    err = error_of(data)
    assert err.field == "fluid.spacing"
    assert "grid cells" in err.message
    assert parse_level(MINIMAL | {"world": {"size": [5000.0, 10000.0]}, "fluid": {"spacing": 1.0}})


def test_docstring_examples_run() -> None:
    failed, attempted = doctest.testmod(game.level)
    assert attempted > 5
    assert failed == 0


def test_the_example_in_the_docs_is_a_valid_level() -> None:
    page = (ROOT / "docs" / "level-format.md").read_text(encoding="utf-8")
    example = page.split("```json\n", 1)[1].split("```", 1)[0]
    level = parse_level(json.loads(example), "level-format.md")
    assert level.body_ids() == ["crate"]
    assert level.goal_ids() == ["basin"]


def test_positions_and_lengths_far_outside_any_world_are_refused() -> None:
    huge_point = [[1.3e154, 0.0], [2.0, 0.0], [1.5, 0.4]]
    err = error_of(MINIMAL | {"colliders": [{"kind": "polygon", "points": huge_point}]})
    assert err.field == "colliders[0].points[0][0]"
    err = error_of(MINIMAL | {"colliders": [{"kind": "circle", "center": [1.0, 0.5], "radius": 1e7}]})
    assert (err.field, err.message) == ("colliders[0].radius", "must be <= 1000000 m, got 10000000.0")


def test_the_documented_fluid_parameters_match_the_solvers_tables():
    """docs/level-format.md lists every solver parameter with the range the loader accepts."""
    from pathlib import Path

    from game.fluid.presets import SOLVER_PARAMETERS

    text = (Path(__file__).resolve().parent.parent / "docs" / "level-format.md").read_text()
    table = text.split("| name | solvers | range | meaning |", 1)[1].split("\n\n", 1)[0]
    rows = {line.split("|")[1].strip().strip("`"): line for line in table.splitlines() if line.startswith("| `")}
    for solver, params in SOLVER_PARAMETERS.items():
        for p in params:
            assert p.name in rows, f"{p.name} is not documented"
            row = rows[p.name]
            for bound in (p.minimum, p.maximum):
                shown = str(int(bound)) if float(bound).is_integer() else f"{bound:g}"
                assert shown in row, f"{p.name} ({solver}): range bound {shown} missing from: {row}"
