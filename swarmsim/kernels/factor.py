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


_BLOCK = 8  # columns whose rotations are applied together, row by row (see remove)


@inner
def remove(L: np.ndarray, n: int, p: int, x: np.ndarray) -> None:
    """Take point ``p`` out of the factor of ``n`` points (``x`` is scratch of length n)."""
    m = n - 1
    for k in range(p, m):  # rows below p move up by one and lose column p: here their first p columns
        row, below = L[k], L[k + 1]
        x[k] = below[p]
        for j in range(p):
            row[j] = below[j]
    # The trailing block, shifted up and left by one (S[i, j] = L[i + 1, j + 1], p <= j <= i < m),
    # holds L22 with L22 L22^T = K22 - x x^T: update it by x x^T, one rotation per column (c, s
    # from the diagonal and x). Each rotation reads its column of S where it lies and writes it
    # in place, moved: an element is read before the one written over it (rows and columns go up).
    # Rotations are applied a block of columns at a time, row by row: rows are contiguous, and
    # independent of each other.
    cos, inv_c, sin = np.empty(_BLOCK), np.empty(_BLOCK), np.empty(_BLOCK)
    for k0 in range(p, m, _BLOCK):
        k1 = min(k0 + _BLOCK, m)
        for k in range(k0, k1):  # the block's own rows: its rotations
            b = k - k0
            lkk = L[k + 1, k + 1]
            r = math.sqrt(lkk * lkk + x[k] * x[k])
            cos[b], inv_c[b], sin[b] = r / lkk, lkk / r, x[k] / lkk
            L[k, k] = r
            for i in range(k + 1, k1):
                lik = (L[i + 1, k + 1] + sin[b] * x[i]) * inv_c[b]
                L[i, k] = lik
                x[i] = cos[b] * x[i] - sin[b] * lik
        i = k1
        while i + 4 <= m:  # every row below: the block's rotations in order, four rows at a time
            r0, r1, r2, r3 = L[i], L[i + 1], L[i + 2], L[i + 3]
            s0, s1, s2, s3 = r1, r2, r3, L[i + 4]  # the rows S[i..i + 3] lie in
            x0, x1, x2, x3 = x[i], x[i + 1], x[i + 2], x[i + 3]
            for k in range(k0, k1):
                b = k - k0
                c, ic, sk = cos[b], inv_c[b], sin[b]
                l0, l1 = (s0[k + 1] + sk * x0) * ic, (s1[k + 1] + sk * x1) * ic
                l2, l3 = (s2[k + 1] + sk * x2) * ic, (s3[k + 1] + sk * x3) * ic
                r0[k], r1[k], r2[k], r3[k] = l0, l1, l2, l3
                x0, x1, x2, x3 = c * x0 - sk * l0, c * x1 - sk * l1, c * x2 - sk * l2, c * x3 - sk * l3
            x[i], x[i + 1], x[i + 2], x[i + 3] = x0, x1, x2, x3
            i += 4
        for rest in range(i, m):
            row, source = L[rest], L[rest + 1]
            xi = x[rest]
            for k in range(k0, k1):
                b = k - k0
                lik = (source[k + 1] + sin[b] * xi) * inv_c[b]
                row[k] = lik
                xi = cos[b] * xi - sin[b] * lik
            x[rest] = xi
    L[m, :n] = 0.0  # the last row, read above as S's last row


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
    """``out[p] = |L^-1 ks[p, :n]|^2`` for ``p < count``; ``ks`` is overwritten by ``L^-1 ks``.

    Forward substitution by rows, written for the loads: a triangular solve of this size is
    bound by them, not by the arithmetic. Eight right-hand sides at a time share each load
    of a row of ``L``, and two rows of ``L`` at a time share each load of the solution;
    the sixteen dot products are vectorised (summed in another order).
    """
    p = 0
    while p + 8 <= count:
        v0, v1, v2, v3 = ks[p], ks[p + 1], ks[p + 2], ks[p + 3]
        v4, v5, v6, v7 = ks[p + 4], ks[p + 5], ks[p + 6], ks[p + 7]
        s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = 0.0
        for j in range(0, n, 2):
            pair = j + 1 < n
            la, lb = L[j], L[j + 1] if pair else L[j]
            jb = j + 1 if pair else j
            a0, a1, a2, a3, a4, a5, a6, a7 = v0[j], v1[j], v2[j], v3[j], v4[j], v5[j], v6[j], v7[j]
            b0, b1, b2, b3, b4, b5, b6, b7 = v0[jb], v1[jb], v2[jb], v3[jb], v4[jb], v5[jb], v6[jb], v7[jb]
            for k in range(j):
                x, y = la[k], lb[k]
                w0, w1, w2, w3, w4, w5, w6, w7 = v0[k], v1[k], v2[k], v3[k], v4[k], v5[k], v6[k], v7[k]
                a0 -= x * w0
                a1 -= x * w1
                a2 -= x * w2
                a3 -= x * w3
                a4 -= x * w4
                a5 -= x * w5
                a6 -= x * w6
                a7 -= x * w7
                b0 -= y * w0
                b1 -= y * w1
                b2 -= y * w2
                b3 -= y * w3
                b4 -= y * w4
                b5 -= y * w5
                b6 -= y * w6
                b7 -= y * w7
            d = 1.0 / la[j]
            a0, a1, a2, a3, a4, a5, a6, a7 = a0 * d, a1 * d, a2 * d, a3 * d, a4 * d, a5 * d, a6 * d, a7 * d
            v0[j], v1[j], v2[j], v3[j], v4[j], v5[j], v6[j], v7[j] = a0, a1, a2, a3, a4, a5, a6, a7
            s0 += a0 * a0
            s1 += a1 * a1
            s2 += a2 * a2
            s3 += a3 * a3
            s4 += a4 * a4
            s5 += a5 * a5
            s6 += a6 * a6
            s7 += a7 * a7
            if not pair:
                break
            y, d = lb[j], 1.0 / lb[j + 1]
            b0, b1, b2, b3 = (b0 - y * a0) * d, (b1 - y * a1) * d, (b2 - y * a2) * d, (b3 - y * a3) * d
            b4, b5, b6, b7 = (b4 - y * a4) * d, (b5 - y * a5) * d, (b6 - y * a6) * d, (b7 - y * a7) * d
            v0[jb], v1[jb], v2[jb], v3[jb], v4[jb], v5[jb], v6[jb], v7[jb] = b0, b1, b2, b3, b4, b5, b6, b7
            s0 += b0 * b0
            s1 += b1 * b1
            s2 += b2 * b2
            s3 += b3 * b3
            s4 += b4 * b4
            s5 += b5 * b5
            s6 += b6 * b6
            s7 += b7 * b7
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
