"""The performance benchmark's machinery (no timings are asserted: those belong to the bench)."""

from __future__ import annotations

import json
import os
import shutil

from game.bench.perf import (
    FLOW_TIMES,
    PHASES,
    collapse_time,
    dam_break,
    median_startups,
    run,
    startup_lines,
    time_frames,
    write_report,
)
from game.level import parse_level
from game.sim import Simulation


def test_the_scene_generator_gives_about_the_asked_particle_count():
    for n in (2_000, 20_000):
        level = parse_level(dam_break(n), "dam")
        sim = Simulation(level)
        sim.step()
        assert abs(sim.particles.count - n) / n < 0.05
        assert len(sim.world.bodies) == 3


def test_phases_add_up_and_a_level_without_bodies_does_no_coupling_work():
    with_bodies = time_frames(dam_break(600, bodies=3), frames=1, warm_frames=0)
    without = time_frames(dam_break(600, bodies=0), frames=1, warm_frames=0)
    for r in (with_bodies, without):
        phases = r["phases_ms_per_frame"]
        assert set(phases) == set(PHASES)
        assert abs(sum(phases.values()) - r["ms_per_frame"]) < 1e-6 * max(r["ms_per_frame"], 1.0) + 1e-9
        assert r["calls"]["solver"] > 0 and r["calls"]["sweep"] > 0 and r["nan"] == 0
        # the cost per substep is the frame's time over the substeps it ran (at least the preset's 4 a step)
        steps = 2 * r["frames"]
        assert r["substeps_run"] >= 4 * steps
        per_substep = r["us_per_particle_step"] * steps / r["substeps_run"]
        assert abs(per_substep - r["us_per_particle_substep"]) < 1e-9 * per_substep
    assert with_bodies["calls"]["coupling"] > 0 and with_bodies["calls"]["bodies"] > 0
    assert without["calls"]["coupling"] == 0 and without["calls"]["bodies"] == 0


def test_bench_perf_writes_its_report(tmp_path):
    out = run(quick=True, out=str(tmp_path), counts=(400, 800), frames=1, memory_counts=(400,), pool=300, rounds=3)
    folder = tmp_path / "perf"
    data = json.loads((folder / "results.json").read_text())
    # every solver at both counts
    assert [(r["solver"], r["particles"] > 600) for r in data["scaling"]] == [
        ("clavet", False), ("clavet", True), ("pbf", False), ("pbf", True), ("flip", False), ("flip", True)]
    # each count's row is its median round
    for row in data["scaling"]:
        assert sorted(row["rounds_ms_per_frame"])[1] == row["ms_per_frame"]
    # timed over the dam break's flow (the front across the tank, into the boxes), not its first frames
    for count in (400, 800):
        span = FLOW_TIMES * collapse_time(parse_level(dam_break(count), "dam"))
        for row in data["scaling"]:
            if (row["particles"] > 600) == (count > 600):
                assert span <= row["frames"] / 60.0 < span + 1.0 / 60.0
    # a fresh cache compiles the kernels, a filled one serves them
    assert data["startup"]["cold_compiled"] > 0 and data["startup"]["warm_compiled"] == 0
    # and it left nothing for the level's first second to compile
    assert data["startup"]["cold_compiled_later"] == 0
    memory = data["memory"][0]
    assert memory["particles"] > 0
    # it measured once the water had flowed (400 particles: a column 0.28 m wide, 2.5 collapse times
    # of sqrt(a / g) are 0.42 s), not only after the first steps
    assert 0.4 < memory["simulated_seconds"] < 0.5
    assert memory["bytes_per_particle"] > 0 and memory["first_steps_bytes_per_particle"] > 0
    table = (folder / "results.md").read_text()
    assert "µs / particle-step" in table and "Skips" in table
    # the machine's speed, probed before, after each round of the dam break and at the end, says
    # how fast this run's minutes were
    probes = data["machine"]["speed_probe_ns"]
    assert len(probes) == 2 + 3 and all(0 < p < 1000 for p in probes)
    assert data["machine"]["speed_probe_when"] == ["at the start", "after round 1", "after round 2",
                                                   "after round 3", "at the end"]
    assert f"{probes[0]:.2f} at the start" in table and f"{probes[2]:.2f} after round 2" in table
    # the settled pool was timed asleep, the stirred one awake, with the default solver and with flip
    for key, solver in (("sleeping", "clavet"), ("sleeping_flip", "flip")):
        sleeping = data["skips"][key]
        assert sleeping["solver"] == solver
        assert sleeping["calm"]["asleep_share"] == 1.0 and sleeping["sloshing"]["asleep_share"] < 1.0
    assert "sloshing (frame cost, flip)" in table
    for name in ("ms-per-frame.png", "us-per-particle-step.png", "phases.png"):
        assert (folder / name).stat().st_size > 1000
    assert out["summary"]["clavet"]["scaling_ratio"] > 0 and out["summary"]["pbf"]["scaling_ratio"] > 0
    # a memory probe whose warm-up compiled (its cache empty or stale) is marked as not comparable
    assert ("Not comparable" in table) == any(r["compiled_kernels"] for r in data["memory"])
    data["memory"][0]["compiled_kernels"] = 3
    write_report(str(folder), data)
    assert "compiled kernels in the probes of clavet at " in (folder / "results.md").read_text()
    data["memory"][0]["compiled_kernels"] = 0
    write_report(str(folder), data)
    assert "Not comparable" not in (folder / "results.md").read_text()
    # the game's window was started as a player starts it, and reached the level's first step, on
    # an empty cache and a filled one, wherever a display could be had (Xvfb makes one)
    window = data["window_startup"]
    if os.environ.get("DISPLAY") or shutil.which("Xvfb"):
        assert window["measured"], window
        assert window["cold_seconds"] > 0 and window["warm_seconds"] > 0
        assert f"cold {window['cold_seconds']:.1f} s" in table
        assert out["summary"]["window_cold_start_seconds"] == window["cold_seconds"]
    else:
        assert not window["measured"] and "not measured (no display" in table


def test_the_start_up_report_names_what_it_could_not_measure_and_the_grid_solvers_level():
    st = {"cold_seconds": 9.5, "cold_compiled": 25, "cold_compiled_later": 0, "warm_seconds": 0.8, "warm_compiled": 0,
          "grid_level": {"level": "09-flood.json", "cold_seconds": 13.3, "cold_compiled": 36, "cold_compiled_later": 1,
                         "warm_seconds": 0.7}}
    text = "\n".join(startup_lines(st, {"measured": False, "reason": "no display (DISPLAY unset) and no Xvfb"}))
    assert "cold numba cache: 9.5 s (25 kernels compiled; 0 more" in text
    assert "09-flood (the grid solver): cold 13.3 s (36 kernels compiled; 1 more in its first second)" in text
    assert "the game's window: not measured (no display" in text
    shown = startup_lines({**st, "grid_level": None}, {"measured": True, "display": "Xvfb", "cold_seconds": 9.7,
                                                        "warm_seconds": 1.4})
    assert "09-flood" not in "\n".join(shown) and "on Xvfb): cold 9.7 s, warm 1.4 s" in "\n".join(shown)


def test_the_start_up_rounds_report_their_median_and_every_round():
    def probe(cold, warm):
        return {"cold_seconds": cold, "cold_compiled": 25, "cold_compiled_later": 0, "warm_seconds": warm,
                "warm_compiled": 0}

    window = {"measured": True, "display": "Xvfb", "cold_seconds": 12.0, "warm_seconds": 1.5}
    rounds = [{"startup": probe(11.0, 0.9), "grid_level": {"level": "09-flood.json", **probe(20.0, 0.9)},
               "window": window},
              {"startup": probe(9.5, 0.8), "grid_level": {"level": "09-flood.json", **probe(13.0, 0.7)},
               "window": {**window, "cold_seconds": 10.0}},
              {"startup": probe(10.1, 1.0), "grid_level": {"level": "09-flood.json", **probe(14.0, 0.8)},
               "window": {**window, "cold_seconds": 13.0}}]
    start, shown_window = median_startups(rounds)
    assert start["cold_seconds"] == 10.1 and start["rounds_cold_seconds"] == [11.0, 9.5, 10.1]
    assert start["rounds_warm_seconds"] == [0.9, 0.8, 1.0] and start["grid_level"]["cold_seconds"] == 14.0
    assert shown_window["cold_seconds"] == 12.0
    text = "\n".join(startup_lines(start, shown_window))
    assert "cold numba cache: 10.1 s (median of 3 rounds: 11.0, 9.5, 10.1)" in text
    assert "cold 14.0 s (median of 3 rounds: 20.0, 13.0, 14.0)" in text
    assert "cold 12.0 s (median of 3 rounds: 12.0, 10.0, 13.0), warm 1.5 s" in text
    assert "in the game's window" not in text  # no round measured the grid solver's level in it
    # a full run's rounds also start the grid solver's level in the window
    for k, cold in enumerate((11.5, 10.4, 10.9)):
        rounds[k]["grid_window"] = {"level": "09-flood.json", **window, "cold_seconds": cold, "warm_seconds": 1.3}
    start, shown_window = median_startups(rounds)
    assert shown_window["grid_level"]["cold_seconds"] == 10.9
    text = "\n".join(startup_lines(start, shown_window))
    assert ("09-flood (the grid solver) in the game's window: cold 10.9 s (median of 3 rounds: 11.5, 10.4, 10.9), "
            "warm 1.3 s") in text
    # a round whose window could not be started stands for them all
    rounds[1]["window"] = {"measured": False, "reason": "the window did not start: no GL"}
    assert median_startups(rounds)[1] == rounds[1]["window"]


def test_a_slow_warm_up_says_it_is_compiling_and_a_cached_one_says_nothing(monkeypatch):
    import time

    import game.sim as simmod

    said = []
    compiled = [0]

    def compiling(solvers):  # numba compiling one kernel after another
        for _ in range(8):
            time.sleep(0.1)
            compiled[0] += 1

    monkeypatch.setattr(simmod, "_compiled_count", lambda: compiled[0])
    monkeypatch.setattr(simmod, "_compile", compiling)
    monkeypatch.setattr(simmod, "_cache_is_cold", lambda solvers=None: False)  # no helper process
    assert simmod.warm_up(["clavet"], notice=said.append) == 8
    assert len(said) == 2 and "compiling" in said[0] and "compiled 8 kernels" in said[1]
    said.clear()
    # a slow load from the cache compiles nothing: no notice, however long it takes
    monkeypatch.setattr(simmod, "_compile", lambda solvers: time.sleep(0.8))
    assert simmod.warm_up(["clavet"], notice=said.append) == 0
    assert said == []


def test_a_warm_up_elsewhere_leaves_an_empty_cache_to_helper_processes(monkeypatch):
    import game.sim as simmod

    compiled_here, started, said = [], [], []

    class Helper:
        def __init__(self, part):
            self.part = part

    monkeypatch.setattr(simmod, "threads", lambda: 2)
    monkeypatch.setattr(simmod, "_cache_is_cold", lambda solvers=None: True)
    monkeypatch.setattr(simmod, "_start_helper", lambda solvers, part="sweep": started.append(part) or Helper(part))
    monkeypatch.setattr(simmod, "_helper_result", lambda helper: {"sweep": 14, "rest": 27}[helper.part])
    monkeypatch.setattr(simmod, "_compile", lambda solvers, part="all": compiled_here.append(part))
    # the window's thread: both parts in helpers, this process only loads what they left
    assert simmod.warm_up(["pbf"], notice=said.append, elsewhere=True) == 41
    assert started == ["sweep", "rest"] and compiled_here == ["all"]
    assert len(said) == 2 and "compiling" in said[0] and "compiled 41 kernels" in said[1]
    # on one thread one helper compiles it all
    started.clear(), compiled_here.clear()
    monkeypatch.setattr(simmod, "threads", lambda: 1)
    monkeypatch.setattr(simmod, "_helper_result", lambda helper: 41)
    assert simmod.warm_up(["pbf"], elsewhere=True) == 41
    assert started == ["all"] and compiled_here == ["all"]
    # a particle solver whose own kernels are not cached, the clamp's being cached: one helper, for
    # all of it (it loads the clamp); a grid solver's own kernels are in both halves (the helper's
    # is its pressure solve), so both halves still go to helpers, and from the command line one
    monkeypatch.setattr(simmod, "threads", lambda: 2)
    monkeypatch.setattr(simmod, "_cache_is_cold", lambda solvers=None: solvers is not None)
    monkeypatch.setattr(simmod, "_helper_result", lambda helper: 6)
    for solver, elsewhere, helpers, here in (("clavet", True, ["all"], ["all"]),
                                              ("flip", True, ["sweep", "rest"], ["all"]),
                                              ("clavet", False, [], ["all"]),
                                              ("flip", False, ["sweep"], ["rest", "all"])):
        started.clear(), compiled_here.clear()
        assert simmod.warm_up([solver], elsewhere=elsewhere) == 6 * len(helpers)
        assert started == helpers and compiled_here == here, (solver, elsewhere)
    monkeypatch.setattr(simmod, "_cache_is_cold", lambda solvers=None: True)
    # the command line's warm-up shares the work with one helper
    started.clear(), compiled_here.clear()
    monkeypatch.setattr(simmod, "threads", lambda: 2)
    monkeypatch.setattr(simmod, "_helper_result", lambda helper: 14)
    assert simmod.warm_up(["pbf"]) == 14
    assert started == ["sweep"] and compiled_here == ["rest", "all"]


def test_the_report_plots_label_narrow_log_axes():
    import doctest

    import game.bench.plot
    from game.bench.plot import _ticks

    result = doctest.testmod(game.bench.plot)
    assert result.attempted > 0 and result.failed == 0
    # the cost per particle-step spans less than a decade: it still gets several labelled ticks
    assert len(_ticks(1.4, 2.4, True)) >= 3
    assert _ticks(1.0, 1000.0, True) == [1.0, 10.0, 100.0, 1000.0]
