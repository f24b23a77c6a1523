"""``splashbox run``: determinism across processes, the dump, the compile cache, bad options."""

from __future__ import annotations

import json

import numpy as np
from conftest import ROOT, run_cli, run_json

SMALL = {
    "world": {"size": [1.0, 0.6]},
    "fluid": {"spacing": 0.04},
    "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [0.3, 0.3]},
                 {"kind": "stream", "position": [0.8, 0.5], "direction": [-1, 0], "speed": 1.5,
                  "width": 0.08, "rate": 60, "stop": 0.5}],
    "colliders": [{"kind": "segment", "a": [0.4, 0.0], "b": [0.7, 0.2], "radius": 0.01},
                  {"kind": "polygon", "points": [[0.8, 0.0], [1.0, 0.0], [1.0, 0.3], [0.9, 0.1]]}],
    "zones": [{"kind": "goal", "id": "low", "min": [0.0, 0.0], "max": [0.5, 0.2], "target": 0.3},
              {"kind": "drain", "min": [0.9, 0.4], "max": [1.0, 0.6]}],
}


def test_same_level_in_two_processes_gives_the_same_state_hash(write_level):
    path = write_level(SMALL)
    first = run_json(path, "--seconds", "1")
    second = run_json(path, "--seconds", "1")
    assert first["state_hash"] == second["state_hash"]
    assert first["particles"] == second["particles"] > 0
    # one thread instead of two: gather-only kernels give the same bits
    third = run_json(path, "--seconds", "1", env={"NUMBA_NUM_THREADS": "1"})
    assert third["state_hash"] == first["state_hash"]


def test_json_summary_has_the_contract_keys(write_level):
    s = run_json(write_level(SMALL), "--seconds", "0.5")
    for key in ("level", "solver", "particles", "emitted", "drained", "escaped", "nan", "steps",
                "sim_seconds", "wall_seconds", "ms_per_step", "goals", "won", "state_hash", "bodies"):
        assert key in s, key
    assert s["steps"] == 60 and abs(s["sim_seconds"] - 0.5) < 1e-9
    assert s["escaped"] == 0 and s["nan"] == 0
    assert s["goals"][0]["id"] == "low" and 0.0 <= s["goals"][0]["fraction"] <= 1.0
    assert s["particles"] + s["drained"] == s["emitted"]


def test_dump_writes_the_trajectory(write_level, tmp_path):
    out = tmp_path / "run.npz"
    s = run_json(write_level(SMALL), "--seconds", "0.5", "--dump", out, "--dump-every", "0.1")
    data = np.load(out)
    frames = len(data["t"])
    assert 5 <= frames <= 7
    assert data["positions"].shape[0] == frames and data["positions"].shape[2] == 2
    assert data["positions"].dtype == np.float32
    last = data["positions"][-1]
    alive = ~np.isnan(last[:, 0])
    assert alive.sum() == s["particles"]
    meta = json.loads(str(data["meta"]))
    assert meta["spacing"] == 0.04 and meta["solver"] == "clavet"


def test_compile_happens_once_per_machine(write_level):
    """A run fills the numba cache and the next run only loads it. (A cold cache's compile is
    covered by the perf bench's start-up test, which pays it once in the suite; this one uses the
    suite's own cache, so it only compiles when it runs first.)"""
    path = write_level(SMALL)
    run_json(path, "--seconds", "0.1")
    warm = run_json(path, "--seconds", "0.1")
    assert warm["jit_compiled"] == 0
    assert "compile_seconds" in warm and "wall_seconds" in warm


def test_bad_options_give_one_line_and_exit_2(write_level):
    path = write_level(SMALL)
    for args, needle in (
        (["--seconds", "-1"], "--seconds"),
        (["--dt", "nan"], "--dt"),
        (["--solver", "magic"], "--solver"),
        (["--spacing", "0.0001"], "spacing"),
        (["--max-particles", "50"], "more than the limit of 50"),
    ):
        proc = run_cli("run", path, *args)
        assert proc.returncode == 2, (args, proc.stderr)
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], proc.stderr
        assert "Traceback" not in proc.stderr


def test_a_solver_the_level_s_preset_has_no_values_for_is_refused_by_the_option():
    proc = run_cli("run", str(ROOT / "levels" / "08-honey.json"), "--solver", "flip")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --solver:") and "honey" in lines[0], proc.stderr


def test_every_level_loads_and_runs():
    names = sorted(p.name for p in (ROOT / "levels").glob("*.json"))
    assert names[:3] == ["01-vessels.json", "02-torricelli.json", "03-slope.json"]  # the thesis' three
    for name in names:
        s = run_json(ROOT / "levels" / name, "--seconds", "0.5")
        assert s["nan"] == 0 and s["escaped"] == 0 and s["particles"] > 0
