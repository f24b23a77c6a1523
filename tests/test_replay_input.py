"""``splashbox run LEVEL --replay FILE`` feeds recorded inputs; bad replays are refused cleanly."""

from __future__ import annotations

import json

from conftest import run_cli, run_json

LEVEL = {
    "world": {"size": [1.0, 0.6]},
    "fluid": {"spacing": 0.04},
    "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [1.0, 0.2]}],
    "colliders": [{"kind": "box", "center": [0.5, 0.45], "size": [0.12, 0.08], "body": "dynamic",
                   "density": 400.0, "id": "crate"}],
}


def replay(tmp_path, events, **extra):
    data = {"format": "splashbox.replay/1", "level": "level.json", "dt": 1 / 120, "steps": 120,
            "events": events, **extra}
    path = tmp_path / "replay.json"
    path.write_text(json.dumps(data))
    return path


def test_a_replayed_drag_moves_the_crate(tmp_path, write_level):
    level = write_level(LEVEL)
    drag = [{"step": 0, "type": "grab", "point": [0.5, 0.45]}]
    drag += [{"step": k, "type": "move", "point": [0.5 + 0.004 * k, 0.45]} for k in range(1, 60)]
    drag += [{"step": 60, "type": "release"}]
    free = run_json(level, "--seconds", "0.6")
    dragged = run_json(level, "--seconds", "0.6", "--replay", replay(tmp_path, drag))
    x_free = free["bodies"][0]["position"][0]
    x_dragged = dragged["bodies"][0]["position"][0]
    # the grip pulled it about 0.24 m to the right of where it floats on its own
    assert x_dragged - x_free > 0.12, (x_free, x_dragged)
    again = run_json(level, "--seconds", "0.6", "--replay", replay(tmp_path, drag))
    assert again["state_hash"] == dragged["state_hash"]


def test_bad_replays_give_one_line_and_exit_2(tmp_path, write_level):
    level = write_level(LEVEL)
    cases = [
        ([{"step": 5, "type": "grab", "point": [0.5, 0.45]}, {"step": 3, "type": "release"}], "events[1].step"),
        ([{"step": 1, "type": "jump"}], "events[0].type"),
        ([{"step": 1, "type": "grab", "point": [0.5]}], "events[0].point"),
        ([{"step": 1, "type": "move", "point": [0.5, float("nan")]}], "events[0].point[1]"),
    ]
    for events, field in cases:
        proc = run_cli("run", level, "--replay", replay(tmp_path, events))
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and field in lines[0] and "Traceback" not in proc.stderr, proc.stderr
    (tmp_path / "broken.json").write_text('{"format": "splashbox.replay/1", "events": [')
    proc = run_cli("run", level, "--replay", tmp_path / "broken.json")
    assert proc.returncode == 2 and "not valid JSON" in proc.stderr
    proc = run_cli("run", level, "--replay", tmp_path / "missing.json")
    assert proc.returncode == 2 and "no such file" in proc.stderr


def test_goals_settle_only_once_every_goal_has_held_still_for_half_a_second():
    import doctest

    import game.replay
    from game.replay import SETTLE_BAND, GoalWatch

    result = doctest.testmod(game.replay)
    assert result.attempted > 0 and result.failed == 0
    watch = GoalWatch(1.0 / 120.0)
    for k in range(watch.window):
        watch.add([{"fraction": 0.5}, {"fraction": 0.2 + 0.001 * k}])  # the second still fills
    assert not watch.settled  # not yet half a second of history
    watch.add([{"fraction": 0.5}, {"fraction": 0.2 + 0.001 * watch.window}])
    assert not watch.settled  # 0.06 over the window: still moving
    for _ in range(watch.window + 1):
        watch.add([{"fraction": 0.5}, {"fraction": 0.3}])
    assert watch.settled
    watch.add([{"fraction": 0.5 + 2 * SETTLE_BAND}, {"fraction": 0.3}])
    assert not watch.settled
