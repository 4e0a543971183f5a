"""Kernels of the world maps: the cell under each robot, and what the maps say there."""

from __future__ import annotations

import math

import numpy as np

from swarmsim.jit import inner, kernel


@inner(inline="always")
def cell(x, size):
    """The grid index of coordinate ``x``, clipped to ``[0, size)``."""
    return min(max(int(math.floor(x)), 0), size - 1)


@kernel("Tuple((i8[::1], i8[::1]))(f8[:, ::1], i8)")
def cells_of(positions, size):
    """The grid cell ``(ix, iy)`` of each position, clipped to the arena."""
    n = positions.shape[0]
    ix, iy = np.empty(n, np.int64), np.empty(n, np.int64)
    for k in range(n):
        ix[k] = cell(positions[k, 0], size)
        iy[k] = cell(positions[k, 1], size)
    return ix, iy


@kernel("Tuple((f8[::1], i1[::1], b1[::1]))(i8[::1], i8[::1], ro(f8[:, ::1]), ro(i1[:, ::1]), ro(b1[:, ::1]))")
def sample(ix, iy, quality, features, denied):
    """q_c, the feature and whether the cell is denied, under each robot."""
    n = len(ix)
    q, f, d = np.empty(n), np.empty(n, np.int8), np.empty(n, np.bool_)
    for k in range(n):
        q[k] = quality[ix[k], iy[k]]
        f[k] = features[ix[k], iy[k]]
        d[k] = denied[ix[k], iy[k]]
    return q, f, d


@kernel("Tuple((f8[::1], i1[::1], b1[::1]))(f8[:, ::1], ro(f8[:, ::1]), ro(i1[:, ::1]), ro(b1[:, ::1]))")
def sample_at(positions, quality, features, denied):
    """:func:`sample` at the cells of ``positions`` (:func:`cells_of` on the maps' grid)."""
    return _sample_at(positions, quality, features, denied)


@inner
def _sample_at(positions, quality, features, denied):
    """The body of :func:`sample_at`."""
    n, size = positions.shape[0], quality.shape[0]
    q, f, d = np.empty(n), np.empty(n, np.int8), np.empty(n, np.bool_)
    for k in range(n):
        x, y = cell(positions[k, 0], size), cell(positions[k, 1], size)
        q[k], f[k], d[k] = quality[x, y], features[x, y], denied[x, y]
    return q, f, d


@kernel("b1(ro(i1[::1]), i1)")
def all_equal(values, value):
    """Whether every entry of ``values`` is ``value``."""
    return _all_equal(values, value)


@inner
def _all_equal(values, value):
    """The body of :func:`all_equal`."""
    for v in values:
        if v != value:
            return False
    return True


@inner
def _lower_envelope(f, n, out, v, z):
    """``out[q] = min_p (q - p)^2 + f[p]`` over p < n (Felzenszwalb and Huttenlocher's exact
    1-D squared distance transform); ``f[p] < 0`` marks a sample that does not exist."""
    k = -1
    for q in range(n):
        if f[q] < 0:
            continue
        while k >= 0:
            p = v[k]
            s = ((f[q] + q * q) - (f[p] + p * p)) / (2.0 * (q - p))
            if s > z[k]:
                break
            k -= 1
        k += 1
        v[k] = q
        z[k] = -np.inf if k == 0 else ((f[q] + q * q) - (f[v[k - 1]] + v[k - 1] * v[k - 1])) / (2.0 * (q - v[k - 1]))
    if k < 0:
        for q in range(n):
            out[q] = -1
        return
    j = 0
    for q in range(n):
        while j < k and z[j + 1] < q:
            j += 1
        d = q - v[j]
        out[q] = d * d + f[v[j]]


@kernel("f8[:, ::1](ro(b1[:, ::1]))")
def distance_to_mask(mask):
    """Euclidean distance from every cell to the nearest cell of ``mask`` (cell centres; 0 on
    the mask; the mask must not be empty): what ``scipy.ndimage.distance_transform_edt(~mask)``
    gives, computed exactly in integers (squared distances) and then square-rooted."""
    rows, cols = mask.shape
    big = max(rows, cols)
    f = np.empty(big, np.int64)
    out = np.empty(big, np.int64)
    v = np.empty(big, np.int64)
    z = np.empty(big + 1)
    column = np.empty((rows, cols), np.int64)  # squared distance along each column
    for c in range(cols):
        for r in range(rows):
            f[r] = 0 if mask[r, c] else -1
        _lower_envelope(f, rows, out, v, z)
        for r in range(rows):
            column[r, c] = out[r]
    dist = np.empty((rows, cols))
    for r in range(rows):
        for c in range(cols):
            f[c] = column[r, c]
        _lower_envelope(f, cols, out, v, z)
        for c in range(cols):
            dist[r, c] = math.sqrt(out[c])
    return dist
