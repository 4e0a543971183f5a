"""A Cholesky factor kept up to date in place as points join and leave (compiled helpers).

``L`` is the lower factor of ``K = L L^T``, stored by rows, of which the leading
``n x n`` block is in use; everything else is zero. A point joins at the end
(:func:`append`: one triangular solve, O(n^2)); a point leaves from any position
(:func:`remove`: its row and column are taken out and the trailing block gets the
rank-one *update* that restores ``L L^T`` for the remaining points, O(n^2)). Both are
backward stable (an update, never a downdate), so the factor stays as accurate as a
fresh one; tests compare it with LAPACK's after thousands of changes.
"""

from __future__ import annotations

import math

import numpy as np

from swarmsim.jit import inner

_DOT = {"reassoc", "contract"}  # dot products may be vectorised (summed in another order)


@inner(fastmath=_DOT)
def dot(a: np.ndarray, b: np.ndarray, n: int) -> float:
    """``sum(a[:n] * b[:n])``."""
    s = 0.0
    for k in range(n):
        s += a[k] * b[k]
    return s


@inner(fastmath=_DOT)
def append(L: np.ndarray, n: int, kv: np.ndarray, kvv: float) -> bool:
    """Grow the factor of ``n`` points by one whose covariances are ``kv[:n]`` and ``kvv``.

    Returns False (and leaves row ``n`` undefined) if the result is not positive definite.
    """
    w = L[n]
    for j in range(n):
        w[j] = (kv[j] - dot(L[j], w, j)) / L[j, j]
    d = kvv - dot(w, w, n)
    if not d > 0.0:
        return False
    w[n] = math.sqrt(d)
    return True


@inner
def remove(L: np.ndarray, n: int, p: int, x: np.ndarray) -> None:
    """Take point ``p`` out of the factor of ``n`` points (``x`` is scratch of length n)."""
    m = n - 1
    for k in range(p, m):  # rows below p move up by one and lose column p
        row, below = L[k], L[k + 1]
        x[k] = below[p]
        for j in range(p):
            row[j] = below[j]
        for j in range(p, k + 1):
            row[j] = below[j + 1]
        row[k + 1] = 0.0
    L[m, :n] = 0.0
    # The trailing block now holds L22 with L22 L22^T = K22 - x x^T: update it by x x^T.
    for k in range(p, m):
        lkk = L[k, k]
        r = math.sqrt(lkk * lkk + x[k] * x[k])
        c = r / lkk
        s = x[k] / lkk
        L[k, k] = r
        for i in range(k + 1, m):
            lik = (L[i, k] + s * x[i]) / c
            L[i, k] = lik
            x[i] = c * x[i] - s * lik


@inner(fastmath=_DOT)
def solve(L: np.ndarray, n: int, y: np.ndarray, out: np.ndarray) -> None:
    """``out[:n] = K^-1 y[:n]`` from the factor (forward, then backward substitution)."""
    for j in range(n):
        out[j] = (y[j] - dot(L[j], out, j)) / L[j, j]
    for i in range(n - 1, -1, -1):
        out[i] /= L[i, i]
        a = out[i]
        row = L[i]
        for j in range(i):
            out[j] -= row[j] * a


@inner(fastmath=_DOT)
def sum_of_squares_solved(L: np.ndarray, n: int, ks: np.ndarray, count: int, out: np.ndarray) -> None:
    """``out[p] = |L^-1 ks[p, :n]|^2`` for ``p < count``; ``ks`` is overwritten.

    Eight right-hand sides at a time share each row of ``L`` (the loads, not the
    arithmetic, bound a triangular solve of this size).
    """
    p = 0
    while p + 8 <= count:
        v0, v1, v2, v3 = ks[p], ks[p + 1], ks[p + 2], ks[p + 3]
        v4, v5, v6, v7 = ks[p + 4], ks[p + 5], ks[p + 6], ks[p + 7]
        s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = 0.0
        for j in range(n):
            lj = L[j]
            a0, a1, a2, a3 = v0[j], v1[j], v2[j], v3[j]
            a4, a5, a6, a7 = v4[j], v5[j], v6[j], v7[j]
            for k in range(j):
                lk = lj[k]
                a0 -= lk * v0[k]
                a1 -= lk * v1[k]
                a2 -= lk * v2[k]
                a3 -= lk * v3[k]
                a4 -= lk * v4[k]
                a5 -= lk * v5[k]
                a6 -= lk * v6[k]
                a7 -= lk * v7[k]
            inv = 1.0 / lj[j]
            a0 *= inv
            a1 *= inv
            a2 *= inv
            a3 *= inv
            a4 *= inv
            a5 *= inv
            a6 *= inv
            a7 *= inv
            v0[j], v1[j], v2[j], v3[j] = a0, a1, a2, a3
            v4[j], v5[j], v6[j], v7[j] = a4, a5, a6, a7
            s0 += a0 * a0
            s1 += a1 * a1
            s2 += a2 * a2
            s3 += a3 * a3
            s4 += a4 * a4
            s5 += a5 * a5
            s6 += a6 * a6
            s7 += a7 * a7
        out[p], out[p + 1], out[p + 2], out[p + 3] = s0, s1, s2, s3
        out[p + 4], out[p + 5], out[p + 6], out[p + 7] = s4, s5, s6, s7
        p += 8
    while p < count:
        v = ks[p]
        s = 0.0
        for j in range(n):
            a = (v[j] - dot(L[j], v, j)) / L[j, j]
            v[j] = a
            s += a * a
        out[p] = s
        p += 1
