"""Replays: recorded inputs reproduce a run; every shipped replay still wins; changed levels and bad
replay files are reported as such."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, run_cli

from game.level import load_level
from game.replay import Recorder, load_replay, next_replay_path, open_level, replay_outcome, simulate
from game.sim import Simulation

REPLAYS = sorted((ROOT / "levels" / "replays").glob("*.json"))
CAMPAIGN = sorted((ROOT / "levels").glob("*.json"))

POOL = {
    "format": "splashbox.level/1",
    "world": {"size": [1.0, 0.6]},
    "fluid": {"spacing": 0.04},
    "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [1.0, 0.2]}],
    "colliders": [{"kind": "box", "center": [0.5, 0.3], "size": [0.12, 0.08], "body": "dynamic",
                   "density": 400.0, "id": "crate"}],
    "zones": [{"kind": "goal", "id": "right", "min": [0.6, 0.0], "max": [1.0, 0.6], "target": 0.1}],
}


def write_pool(folder: Path) -> Path:
    path = folder / "pool.json"
    path.write_text(json.dumps(POOL))
    return path


def record_drag(level_path: Path, steps: int = 90) -> tuple[Path, Simulation]:
    """Drag the crate down and sideways through the game's own recorder, then save the replay."""
    sim = Simulation(load_level(level_path))
    recorder = Recorder.attach(sim)
    for k in range(steps):
        if k == 10:
            sim.grab(tuple(sim.world.bodies[0].body.position))
        elif 10 < k < 60:
            x, y = sim.world.bodies[0].body.position
            sim.move((0.5 + 0.004 * (k - 10), 0.3 - 0.003 * (k - 10)))
        elif k == 60:
            sim.release()
        sim.step()
    out = Path(next_replay_path(str(level_path)))
    recorder.save(sim, str(out))
    return out, sim


def test_a_recorded_drag_replays_to_the_same_state_in_a_new_process(tmp_path):
    level = write_pool(tmp_path)
    path, sim = record_drag(level)
    assert path == tmp_path / "replays" / "pool-1.json"
    data = json.loads(path.read_text())
    assert data["level"] == "../pool.json" and data["steps"] == 90
    assert [e["type"] for e in data["events"]][:2] == ["grab", "move"] and data["events"][-1]["type"] == "release"
    # the drag really moved the crate: without the inputs it ends elsewhere
    free = Simulation(load_level(level))
    free.run(90 * free.dt)
    assert abs(free.world.bodies[0].body.position.x - sim.world.bodies[0].body.position.x) > 0.05

    proc = run_cli("replay", path, "--check", "--json")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["state_hash"] == sim.state_hash() == data["expect"]["state_hash"]
    assert summary["check"]["ok"] and summary["check"]["state_hash_compared"]
    # run LEVEL --replay takes the same inputs
    ran = json.loads(run_cli("run", level, "--replay", path, "--seconds", 90 * sim.dt, "--json").stdout)
    assert ran["state_hash"] == sim.state_hash()
    assert next_replay_path(str(level)).endswith("pool-2.json")


def test_same_hash_with_one_and_two_threads_and_after_reordering(tmp_path):
    level = write_pool(tmp_path)
    path, sim = record_drag(level)
    hashes = set()
    for threads in ("1", "2"):
        proc = run_cli("replay", path, "--json", env={"NUMBA_NUM_THREADS": threads})
        assert proc.returncode == 0, proc.stderr
        hashes.add(json.loads(proc.stdout)["state_hash"])
    assert hashes == {sim.state_hash()}

    # shuffle the particle arrays halfway through: the state is the same set of particles
    replay = load_replay(path)
    shuffled = []

    def shuffle(s):
        if s.step_count in (30, 70):
            order = np.random.default_rng(s.step_count).permutation(s.particles.count)
            s.particles.permute(order)
            shuffled.append(s.step_count)

    again = simulate(replay, load_level(level), on_step=shuffle)
    assert shuffled == [30, 70]
    assert again.state_hash() == sim.state_hash()


@pytest.mark.parametrize("path", REPLAYS, ids=[p.stem for p in REPLAYS])
def test_every_shipped_replay_passes_check(path):
    outcome = replay_outcome(load_replay(path))
    assert not outcome.level_changed, f"{path.name}: its level changed; record it again"
    assert outcome.differences == [], outcome.differences
    assert outcome.summary["won"]
    assert outcome.summary["escaped"] == 0 and outcome.summary["nan"] == 0


def test_every_campaign_level_has_a_winning_replay():
    winning = set()
    for path in REPLAYS:
        data = json.loads(path.read_text())
        if data["expect"].get("won"):
            winning.add((path.parent / data["level"]).resolve())
    missing = [p.name for p in CAMPAIGN if p.resolve() not in winning]
    assert missing == []


def test_a_changed_level_is_reported_as_changed_not_as_a_mismatch(tmp_path):
    level = write_pool(tmp_path)
    path, _ = record_drag(level, steps=30)
    changed = dict(POOL, fluid={"spacing": 0.05})
    level.write_text(json.dumps(changed))
    proc = run_cli("replay", path, "--check")
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "level changed" in lines[0] and "level_sha256" in lines[0]
    assert "differs" not in proc.stdout
    # without --check it warns and still runs
    proc = run_cli("replay", path)
    assert proc.returncode == 0 and "changed since this replay was recorded" in proc.stderr


def test_a_different_outcome_exits_3_and_says_what_differs(tmp_path):
    level = write_pool(tmp_path)
    path, _ = record_drag(level, steps=30)
    data = json.loads(path.read_text())
    data["expect"]["goals"]["right"] += 0.3
    data["expect"]["won"] = not data["expect"]["won"]
    path.write_text(json.dumps(data))
    proc = run_cli("replay", path, "--check")
    assert proc.returncode == 3
    assert "goals.right" in proc.stderr and "won" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_bad_replay_files_give_one_line_and_exit_2(tmp_path):
    level = write_pool(tmp_path)
    good = {"format": "splashbox.replay/1", "level": "pool.json", "dt": 1 / 120, "steps": 40, "events": []}
    cases = {
        "format": dict(good, format="splashbox.replay/0"),
        "events[1].step": dict(good, events=[{"step": 9, "type": "release"}, {"step": 3, "type": "release"}]),
        "events[0].point": dict(good, events=[{"step": 2, "type": "grab", "point": [0.1, 0.55]}]),
        "level": dict(good, level="no-such-level.json"),
        "steps": dict(good, steps=-1),
    }
    for field, data in cases.items():
        path = tmp_path / "bad.json"
        path.write_text(json.dumps(data))
        proc = run_cli("replay", path, "--check")
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2, (field, proc.stderr)
        assert len(lines) == 1 and f": {field}:" in lines[0] and str(path) in lines[0], (field, lines)
        assert "Traceback" not in proc.stderr
    # the grab that finds no body is refused by run --replay too
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(cases["events[0].point"]))
    proc = run_cli("run", level, "--replay", path, "--seconds", "0.2")
    assert proc.returncode == 2 and "events[0].point" in proc.stderr and "no dynamic body" in proc.stderr


def test_a_replay_travels_with_its_level(tmp_path):
    """Replays name their level relative to themselves, so a copied folder still plays."""
    level = write_pool(tmp_path / "a" if (tmp_path / "a").mkdir() is None else tmp_path)
    path, sim = record_drag(level, steps=30)
    moved = tmp_path / "b"
    shutil.copytree(tmp_path / "a", moved)
    outcome = replay_outcome(load_replay(moved / "replays" / "pool-1.json"))
    assert not outcome.level_changed and outcome.summary["state_hash"] == sim.state_hash()


INTERACTIVE = [p for p in REPLAYS if json.loads(p.read_text())["events"]]


@pytest.mark.parametrize("path", INTERACTIVE, ids=[p.stem for p in INTERACTIVE])
def test_a_level_that_needs_the_player_is_not_won_without_the_replays_inputs(path):
    replay = load_replay(path)
    level, _ = open_level(replay)
    sim = Simulation(level, dt=replay.dt)
    sim.run(replay.steps * replay.dt)
    assert not sim.won, f"{path.name}: the level wins by itself"
