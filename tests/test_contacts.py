"""The wall contacts' shared store: where a particle's slots lie never changes what it finds."""

from __future__ import annotations

import numpy as np
import pytest

from game import threads
from game.fluid.boundary import MAX_CONTACTS, Contacts
from game.level import parse_level
from game.sim import Simulation


def wet_floor_sim() -> Simulation:
    """Water two rows deep on the floor of a long, low tank, a post standing in it and a box floating
    on it: nearly every particle touches the floor, those by the walls and the post two surfaces."""
    level = parse_level({
        "format": "splashbox.level/1",
        "world": {"size": [12.0, 0.5], "bounds": "closed"},
        "fluid": {"preset": "water", "spacing": 0.02, "solver": "pbf"},
        "emitters": [{"kind": "block", "min": [0.0, 0.0], "max": [12.0, 0.04]}],
        "colliders": [
            {"kind": "box", "center": [6.0, 0.1], "size": [0.05, 0.2]},
            {"kind": "box", "center": [3.0, 0.06], "size": [0.3, 0.08], "body": "dynamic", "density": 500.0},
        ],
    }, "wet floor")
    sim = Simulation(level)
    sim.step()
    return sim


def found(sim: Simulation, contacts: Contacts) -> list[list[tuple]]:
    """Every particle's contacts as (distance, normal, point, owner), in the order they were found."""
    sim.contacts = contacts
    n = sim.particles.count
    sim._contacts(n, sim.body_current)
    out = []
    for first, end in contacts.span[:n]:
        out.append([(float(contacts.distance[s]), tuple(contacts.normal[s]), tuple(contacts.point[s]),
                     int(contacts.owner[s])) for s in range(first, end)])
    return out


@pytest.fixture
def restore_threads():
    previous = threads.threads()
    yield
    threads.set_threads(previous)


@pytest.mark.parametrize("thread_count", [1, 2])
def test_a_store_too_small_grows_and_finds_what_a_full_one_finds(thread_count, restore_threads):
    threads.set_threads(thread_count)
    sim = wet_floor_sim()
    n = sim.particles.count
    assert n > threads.MIN_SPLIT  # two threads do split the search
    full = found(sim, Contacts(n, MAX_CONTACTS * (n + 64)))
    small = Contacts(n)
    slots_before = small.slots
    assert slots_before < n  # half a slot a particle
    grown = found(sim, small)
    assert small.slots > slots_before
    assert grown == full
    counts = np.array([len(c) for c in full])
    assert counts.sum() > slots_before and counts.max() >= 2  # the floor for most; a wall, the post or the box
    assert any(sim.colliders.body[owner] >= 0 for c in full for *_, owner in c)  # the floating box is found
    # each particle's slots lie inside the store and no two particles share one
    taken = np.zeros(small.slots, dtype=int)
    for first, end in small.span[:n]:
        assert 0 <= first <= end <= small.slots and end - first <= MAX_CONTACTS
        taken[first:end] += 1
    assert taken.max() == 1


def test_the_water_flows_the_same_whatever_the_store_started_at():
    """A run whose store grew in its first search and one that had every slot from the start end in
    the same state, to the bit."""
    def run(slots: int) -> str:
        sim = wet_floor_sim()
        sim.contacts = Contacts(sim.particles.capacity, slots)
        for _ in range(20):
            sim.step()
        return sim.state_hash()

    assert run(0) == run(MAX_CONTACTS * 100_000)
