"""The accuracy benchmark's measurements on synthetic data with known answers, and each case run
once at a coarse resolution."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import run_cli

from game.bench import measure
from game.bench.accuracy import CASES, run_case
from game.bench.report import pareto


def lattice(x0, x1, y0, y1, s):
    xs = np.arange(x0 + s / 2, x1, s)
    ys = np.arange(y0 + s / 2, y1, s)
    gx, gy = np.meshgrid(xs, ys)
    return np.column_stack([gx.ravel(), gy.ravel()])


def test_a_front_that_follows_the_experiment_has_no_error_and_a_faster_one_has_its_excess():
    a = 0.25
    T = np.linspace(0, 3.5, 200)
    Z = np.interp(T, measure.MARTIN_MOYCE_SMALL[:, 0], measure.MARTIN_MOYCE_SMALL[:, 1])
    t = T / math.sqrt(2 * measure.G / a)
    error, _, _ = measure.front_error(t, Z * a, a)
    assert error < 1e-3  # only the interpolation between samples
    error, _, _ = measure.front_error(t, 1.1 * Z * a, a)
    assert error == pytest.approx(0.1, abs=2e-3)
    # a run too short to reach T = 2.95 cannot be scored
    assert measure.front_error(t[:50], Z[:50] * a, a)[0] == math.inf


def test_surface_front_and_volume_of_a_lattice():
    s = 0.02
    block = lattice(0.0, 0.4, 0.0, 0.3, s)
    assert measure.surface_height(block, s) == pytest.approx(0.3)
    assert measure.surge_front(block, s) == pytest.approx(0.4)
    assert measure.uncompressed_height(len(block), s, 0.4) == pytest.approx(0.3)
    # two basins: the right one 3 spacings lower
    right = lattice(0.6, 1.0, 0.0, 0.24, s)
    both = np.vstack([block, right])
    left_h = measure.surface_height(both, s, 0.0, 0.5)
    right_h = measure.surface_height(both, s, 0.5, 1.0)
    assert (left_h - right_h) / s == pytest.approx(3.0)


def test_volume_drift_of_synthetic_surfaces():
    t = np.arange(0, 301) * 0.1  # 30 s, every 0.1 s
    settled = np.full_like(t, 0.19)
    assert measure.volume_drift(t, settled) == pytest.approx(0.0)
    # a collapse that settles in 5 s, then nothing moves: no drift
    collapsing = np.where(t < 5.0, 0.5 - 0.062 * t, 0.19)
    assert measure.volume_drift(t, collapsing) == pytest.approx(0.0, abs=1e-12)
    # water that keeps sinking, 3 % of its height from 10 s to 30 s
    sinking = 0.2 * (1.0 - 0.03 * np.clip((t - 10.0) / 20.0, 0.0, 1.0))
    assert measure.volume_drift(t, sinking) == pytest.approx(0.03, abs=0.002)
    # sloshing about a constant level averages out over the windows
    sloshing = 0.2 + 0.01 * np.sin(2 * math.pi * t / 0.5)
    assert measure.volume_drift(t, sloshing) < 1e-3
    assert measure.volume_drift([], []) == math.inf


def test_jet_speed_and_submerged_fraction():
    pos = np.array([[1.0, 1.0], [1.01, 1.0], [3.0, 3.0]])
    vel = np.array([[3.0, 4.0], [0.0, 5.0], [100.0, 0.0]])
    assert measure.jet_speed(pos, vel, 0.9, 1.1, 0.9, 1.1) == pytest.approx(5.0)
    assert math.isnan(measure.jet_speed(pos, vel, 5, 6, 5, 6))
    # the horizontal part only: a jet leaving a wall at 3 m/s that gravity has given 4 m/s downwards
    assert measure.jet_speed(pos, vel, 0.9, 1.1, 0.9, 1.1, horizontal=True) == pytest.approx(1.5)
    leftward = np.array([[-3.0, -4.0], [-3.0, 0.0]])
    assert measure.jet_speed(pos[:2], leftward, 0.9, 1.1, 0.9, 1.1, horizontal=True) == pytest.approx(3.0)
    assert measure.torricelli_speed(0.8) == pytest.approx(math.sqrt(2 * 9.81 * 0.8))
    assert measure.submerged_fraction((0.0, 0.0), 0.0, 0.1, 0.05) == pytest.approx(0.75, abs=0.01)
    assert measure.submerged_fraction((0.0, 0.0), math.pi / 2, 0.1, -0.05) == pytest.approx(0.25, abs=0.01)
    far = measure.water_line_away_from(np.vstack([lattice(0, 1, 0, 0.4, 0.02), [[0.5, 0.9]]]), 0.02, [0.5], 0.1)
    assert far == pytest.approx(0.4)


def test_pareto_front():
    points = [(1.0, 0.5), (2.0, 0.1), (3.0, 0.2), (0.5, 0.9), (2.0, 0.1)]
    assert pareto(points) == [True, True, False, True, True]


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_each_case_runs_at_coarse_resolution_to_a_finite_error(case):
    seconds = {"dambreak": 0.35, "hydrostatic": 0.4, "vessels": 0.5, "torricelli": 0.4, "floating": 0.4,
               "volume": 0.5}[case.name]
    result = run_case(case, "clavet", 1 / 60, 0.04, None, seconds)
    assert result["nan"] == 0 and result["escaped"] == 0
    assert math.isfinite(result["error"]) and result["error"] >= 0.0
    assert result["wall_seconds"] > 0 and result["particles"] > 0


def test_bench_accuracy_writes_its_report(tmp_path, monkeypatch):
    from game.bench import accuracy

    two = [("clavet", 1 / 60, 0.04, None), ("clavet", 1 / 120, 0.04, None)]
    monkeypatch.setattr(accuracy, "settings", lambda quick: two)
    short = [accuracy.Case(c.name, c.level, c.what, c.limit, 0.35, 0.35) for c in CASES
             if c.name in ("dambreak", "vessels")]
    out = accuracy.run(quick=True, out=str(tmp_path), cases=short)
    folder = tmp_path / "accuracy"
    data = json.loads((folder / "results.json").read_text())
    assert len(data["runs"]) == 4 and {r["case"] for r in data["runs"]} == {"dambreak", "vessels"}
    table = (folder / "results.md").read_text()
    assert "| solver |" in table and "dambreak" in table
    for name in ("pareto-dambreak.png", "pareto-vessels.png", "dambreak-front.png"):
        assert (folder / name).stat().st_size > 1000
    assert set(out["summary"]) == {"dambreak", "vessels"}


def test_bench_bad_options_exit_2(tmp_path):
    proc = run_cli("bench", "speed")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    blocker = tmp_path / "file"
    blocker.write_text("x")
    proc = run_cli("bench", "accuracy", "--quick", "--out", blocker)
    assert proc.returncode == 2 and "--out" in proc.stderr and "Traceback" not in proc.stderr
