"""The store's kernel (swarmsim/kernels/store.py) against the step-by-step formulation it replaced.

``previous_offer`` is the kernel's earlier form, in plain Python: every full-store offer squares the
distances to the store, scans them for a point no farther than the closest pair, and on a
replacement squares the distances to the replaced slot, lists the slots within the margin of their
nearest-neighbour distance, recomputes the lost ones and the closest pair. The kernel now skips
passes (a hint slot, counts before scans, flags) and must leave every array as that form would,
bit for bit, whatever the offers: duplicates, points on a lattice (equal distances), walks.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmsim.rng import state_words
from swarmsim.store import ObservationStore

MARGIN, TINY = 1e-9, 1e-199


def _high(near):
    return near * near * (1.0 + MARGIN) + TINY


def _squares(here, n, x, y):
    return [(here[k, 0] - x) * (here[k, 0] - x) + (here[k, 1] - y) * (here[k, 1] - y) for k in range(n)]


def _first_min(values):
    return values.index(min(values)) if values else 0


def previous_offer(a, i, x, y, v, t, draw, max_age):
    """Offer (x, y) to robot i of the arrays ``a`` (a dict of ObservationStore's arrays)."""
    pos, nn, count = a["pos"], a["nn_dist"], a["count"]
    capacity, n, here = pos.shape[1], int(count[i]), pos[i]

    def write(slot):
        pos[i, slot] = x, y
        a["value"][i, slot], a["time"][i, slot] = v, t
        a["version"][i] += 1
        a["slot_version"][i, slot] += 1

    square = _squares(here, n, x, y)
    if n < capacity:
        for k in range(n):
            if square[k] <= _high(nn[i, k]):
                nn[i, k] = min(nn[i, k], math.sqrt(square[k]))
        write(n)
        nn[i, n] = math.sqrt(min(square, default=math.inf))
        count[i] = n + 1
        a["closest"][i] = _first_min(list(nn[i, :n + 1]))
        return
    slot = -1
    if max_age >= 0:
        oldest = _first_min(list(a["time"][i, :n]))
        if t - a["time"][i, oldest] > max_age:
            slot = oldest
    if slot < 0:
        first = int(a["closest"][i])
        limit = nn[i, first]
        lo, hi = limit * limit * (1.0 - MARGIN) - TINY, _high(limit)
        if any(s < lo or (s <= hi and not math.sqrt(s) > limit) for s in square):
            return
        slot = first
        if not draw < 0.5:
            other = _squares(here, n, here[first, 0], here[first, 1])
            other[first] = math.inf
            d = math.sqrt(min(other))
            slot = next(k for k in range(n) if other[k] <= _high(d) and math.sqrt(other[k]) == d)
    other = _squares(here, n, here[slot, 0], here[slot, 1])
    other[slot] = square[slot] = math.inf
    lost = []
    for k in range(n):
        if k == slot or not (other[k] <= _high(nn[i, k]) or square[k] <= _high(nn[i, k])):
            continue
        if other[k] <= _high(nn[i, k]) and math.sqrt(other[k]) == nn[i, k]:
            lost.append(k)
        elif square[k] <= _high(nn[i, k]):
            nn[i, k] = min(nn[i, k], math.sqrt(square[k]))
    write(slot)
    nn[i, slot] = math.sqrt(min(square))
    for k in lost:
        dist = _squares(here, n, here[k, 0], here[k, 1])
        dist[k] = math.inf
        nn[i, k] = math.sqrt(min(dist))
    a["closest"][i] = _first_min(list(nn[i, :n]))


@st.composite
def offer_runs(draw):
    robots, capacity = draw(st.integers(1, 3)), draw(st.integers(1, 7))
    steps = draw(st.integers(1, 60))
    kind = draw(st.sampled_from(["lattice", "walk", "still"]))
    gen = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if kind == "lattice":  # few distinct points: duplicates and equal distances
        points = gen.integers(0, 4, (steps, robots, 2)).astype(float) * 0.5
    elif kind == "walk":
        points = np.cumsum(gen.normal(0, 0.6, (steps, robots, 2)), axis=0)
    else:  # robots that stop and go, at a constant speed along the axes
        points = np.cumsum(gen.integers(0, 2, (steps, robots, 2)) * 0.25, axis=0)
    observe = gen.random((steps, robots)) < draw(st.sampled_from([0.5, 1.0]))
    max_age = draw(st.sampled_from([None, 0, 3]))
    return robots, capacity, points, observe, gen.random((steps, robots)), max_age, draw(st.integers(1, 9))


@settings(max_examples=300, deadline=None)
@given(offer_runs(), st.booleans())
def test_the_kernel_leaves_the_arrays_of_the_previous_formulation(run, drawn):
    """The arrays of the previous formulation, the draws made in Python or in the compiled call."""
    robots, capacity, points, observe, values, max_age, log_steps = run
    store = ObservationStore(robots, capacity, max_age)
    store.LOG_STEPS = log_steps  # the log applied every few steps: hints carry over a robot's offers
    ref = {name: getattr(store, name).copy() for name in ObservationStore._ARRAYS}
    rng_store, rng_ref = np.random.default_rng(3), np.random.default_rng(3)
    for t in range(len(points)):
        idx = np.flatnonzero(observe[t])
        store.add(idx, points[t, idx], values[t, idx], t, rng_store, state_words(rng_store) if drawn else None)
        full = [i for i in idx if ref["count"][i] >= capacity]
        draws = dict(zip(full, rng_ref.random(len(full)) if full else [], strict=True))
        for i in idx:
            previous_offer(ref, i, *points[t, i], values[t, i], t, draws.get(i, math.nan),
                           -1 if max_age is None else max_age)
    for name in ObservationStore._ARRAYS:
        assert np.array_equal(getattr(store, name), ref[name]), name
    assert rng_store.bit_generator.state == rng_ref.bit_generator.state
