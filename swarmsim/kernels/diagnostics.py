"""Kernel of the mechanism diagnostics: one step's counts (see :mod:`swarmsim.diagnostics`)."""

from __future__ import annotations

import math

import numpy as np

from swarmsim.jit import inner, kernel
from swarmsim.kernels.world import _all_equal, cell


@kernel("void(i8[::1], i8[::1], b1[:, ::1])")
def mark(ix, iy, visited):
    """``visited[ix[k], iy[k]] = True`` for every k."""
    for k in range(len(ix)):
        visited[ix[k], iy[k]] = True


@kernel("void(f8[:, ::1], b1[:, ::1])")
def mark_at(positions, visited):
    """Mark the cells of ``positions`` (:func:`swarmsim.kernels.world.cells_of` on the grid of
    ``visited``) visited."""
    size = visited.shape[0]
    for k in range(positions.shape[0]):
        visited[cell(positions[k, 0], size), cell(positions[k, 1], size)] = True


@kernel("b1(f8[:, ::1], b1[:, ::1], i1[::1], i1[::1], u1[::1], i8)")
def visit_and_record(positions, visited, state, belief, buffer, at):
    """:func:`mark_at`, the step's bytes (``positions``, ``state``, ``belief``, as
    :class:`swarmsim.outcomes.TrajectoryHash` chains them) written into ``buffer`` from ``at``, and
    whether every belief equals the first (:func:`swarmsim.kernels.world.all_equal`)."""
    size = visited.shape[0]
    for k in range(positions.shape[0]):
        visited[cell(positions[k, 0], size), cell(positions[k, 1], size)] = True
    _write_step(positions, state, belief, buffer, at)
    return len(belief) == 0 or _all_equal(belief, belief[0])


@kernel("void(f8[:, ::1], i1[::1], i1[::1], u1[::1], i8)")
def write_step(positions, state, belief, buffer, at):
    """One step's bytes as :class:`swarmsim.outcomes.TrajectoryHash` chains them (``positions``,
    then ``state``, then ``belief``) written into ``buffer`` from ``at``."""
    _write_step(positions, state, belief, buffer, at)


@inner
def _write_step(positions, state, belief, buffer, at):
    """The body of :func:`write_step`: the one place that lays out a step's bytes (the positions as
    8-byte words where they fall on a word of the buffer: the same bytes, a few times faster)."""
    flat = positions.reshape(-1)
    if at % 8 == 0 and len(buffer) % 8 == 0:
        words, source, first = buffer.view(np.uint64), flat.view(np.uint64), at // 8
        for k in range(len(source)):
            words[first + k] = source[k]
        at += 8 * len(source)
    else:
        part = flat.view(np.uint8)
        buffer[at:at + len(part)] = part
        at += len(part)
    for part in (state.view(np.uint8), belief.view(np.uint8)):
        buffer[at:at + len(part)] = part
        at += len(part)


@kernel("f8[::1](f8[::1], f8[::1])")
def abs_errors(mean, truth):
    """``|clip(mean, 0, 1) - truth|`` elementwise, numpy's clip exactly (NaN passes through)."""
    out = np.empty(len(mean))
    for k in range(len(mean)):
        m = mean[k]
        m = m if m > 0.0 or math.isnan(m) else 0.0
        m = m if m < 1.0 or math.isnan(m) else 1.0
        out[k] = abs(m - truth[k])
    return out


@kernel("i8(i8, i8[::1], i8[::1])")
def largest_component(count, pair_i, pair_j):
    """Size of the largest connected component of the graph on ``count`` nodes with edges (i, j).

    Union-find by size with path halving.
    """
    if count == 0:
        return 0
    parent = np.arange(count)
    size = np.ones(count, np.int64)
    largest = 1
    for k in range(len(pair_i)):
        a, b = pair_i[k], pair_j[k]
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        while parent[b] != b:
            parent[b] = parent[parent[b]]
            b = parent[b]
        if a != b:
            if size[a] > size[b]:
                a, b = b, a
            parent[a] = b
            size[b] += size[a]
            largest = max(largest, size[b])
    return largest


@kernel("void(i8[::1], i8[::1], b1[::1], i1[::1], i1, i8[::1], i8[::1])")
def count_step(pair_i, pair_j, on_denied, state, in_d, counts, sums):
    """One step's counts, a robot in D where ``state`` is ``in_d``: into ``counts`` (largest
    component, robots in D, robots on a denied cell, of which in D, pair ends in D), and added
    to ``sums`` (steps, pairs, pair ends in D, largest components, robots in D, on a denied
    cell, of which in D)."""
    _count_step(pair_i, pair_j, on_denied, state, in_d, counts, sums)


@kernel("f8[:, :, ::1](ro(f8[:, ::1]), ro(i1[:, ::1]), ro(b1[:, ::1]))")
def pack_maps(quality, features, denied):
    """The three maps in one array, ``[x, y] = (q_c, code)`` with ``code = features + 128 + 256 * denied``
    (exact in a float64): one cache line per robot for :func:`sample_packed_and_count`."""
    rows, cols = quality.shape
    out = np.empty((rows, cols, 2))
    for x in range(rows):
        for y in range(cols):
            out[x, y, 0] = quality[x, y]
            out[x, y, 1] = np.float64(np.int64(features[x, y]) + 128 + 256 * np.int64(denied[x, y]))
    return out


@kernel("Tuple((f8[::1], i1[::1], b1[::1]))(f8[:, ::1], f8[:, :, ::1], i8[::1], i8[::1], i1[::1], i1, i8[::1],"
        " i8[::1])")
def sample_packed_and_count(positions, packed, pair_i, pair_j, state, in_d, counts, sums):
    """The maps of :func:`pack_maps` sampled at ``positions`` (the values of
    :func:`swarmsim.kernels.world.sample_at` on the maps packed: q_c, the feature, whether denied),
    then :func:`count_step` with the robots on denied cells so found."""
    q, f, on_denied = _sample_packed(positions, packed)
    _count_step(pair_i, pair_j, on_denied, state, in_d, counts, sums)
    return q, f, on_denied


@inner
def _sample_packed(positions, packed):
    """q_c, the feature and whether denied under each robot, from the maps of :func:`pack_maps`."""
    n, size = positions.shape[0], packed.shape[0]
    q, f, on_denied = np.empty(n), np.empty(n, np.int8), np.empty(n, np.bool_)
    for k in range(n):
        x, y = cell(positions[k, 0], size), cell(positions[k, 1], size)
        code = np.int64(packed[x, y, 1])
        q[k], f[k], on_denied[k] = packed[x, y, 0], (code & 255) - 128, code >= 256
    return q, f, on_denied


@inner
def _count_step(pair_i, pair_j, on_denied, state, in_d, counts, sums):
    """The body of :func:`count_step`."""
    n = len(on_denied)
    d_robots = denied = denied_d = degree_d = 0
    for k in range(n):
        d = state[k] == in_d
        d_robots += d
        denied += on_denied[k]
        denied_d += on_denied[k] and d
    for k in range(len(pair_i)):
        degree_d += (state[pair_i[k]] == in_d) + (state[pair_j[k]] == in_d)
    cluster = largest_component(n, pair_i, pair_j)
    counts[0], counts[1], counts[2], counts[3], counts[4] = cluster, d_robots, denied, denied_d, degree_d
    sums[0] += 1
    sums[1] += len(pair_i)
    sums[2] += degree_d
    sums[3] += cluster
    sums[4] += d_robots
    sums[5] += denied
    sums[6] += denied_d
