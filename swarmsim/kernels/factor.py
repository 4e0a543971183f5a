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
_FMA = {"contract"}  # fused multiply-adds only: the order of every sum is the one written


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
    for j in range(n):  # times the diagonal's reciprocal, which does not wait for the entries before
        w[j] = (kv[j] - dot(L[j], w, j)) * (1.0 / L[j, j])
    d = kvv - dot(w, w, n)
    if not d > 0.0:
        return False
    w[n] = math.sqrt(d)
    return True


_BLOCK = 8  # columns whose rotations are applied together, row by row (see remove)


@inner(fastmath=_FMA)
def remove(L: np.ndarray, n: int, p: int, x: np.ndarray) -> None:
    """Take point ``p`` out of the factor of ``n`` points (``x`` is scratch of length n)."""
    m = n - 1
    for k in range(p, m):  # rows below p move up by one and lose column p: here their first p columns
        row, below = L[k], L[k + 1]
        x[k] = below[p]
        for j in range(p):
            row[j] = below[j]
    # The trailing block, shifted up and left by one (S[i, j] = L[i + 1, j + 1], p <= j <= i < m),
    # holds L22 with L22 L22^T = K22 - x x^T: update it by x x^T, one Givens rotation per column,
    # (S[i, k], x[i]) -> (c S[i, k] + s x[i], c x[i] - s S[i, k]) with c, s from the diagonal and x
    # (each new x from the old S, so a row's chain of rotations is one fused multiply-add long a
    # column). Each rotation reads its column of S where it lies and writes it in place, moved: an
    # element is read before the one written over it (rows and columns go up). Rotations are
    # applied a block of columns at a time, row by row: rows are contiguous, and independent.
    cos, sin = np.empty(_BLOCK), np.empty(_BLOCK)
    for k0 in range(p, m, _BLOCK):
        k1 = min(k0 + _BLOCK, m)
        for k in range(k0, k1):  # the block's own rows: its rotations
            b = k - k0
            lkk = L[k + 1, k + 1]
            r = math.sqrt(lkk * lkk + x[k] * x[k])
            inv_r = 1.0 / r
            c, sk = lkk * inv_r, x[k] * inv_r
            cos[b], sin[b] = c, sk
            L[k, k] = r
            for i in range(k + 1, k1):
                v = L[i + 1, k + 1]
                L[i, k] = c * v + sk * x[i]
                x[i] = c * x[i] - sk * v
        i = k1
        while i + 4 <= m:  # every row below: the block's rotations in order, four rows at a time
            r0, r1, r2, r3 = L[i], L[i + 1], L[i + 2], L[i + 3]
            s0, s1, s2, s3 = r1, r2, r3, L[i + 4]  # the rows S[i..i + 3] lie in
            x0, x1, x2, x3 = x[i], x[i + 1], x[i + 2], x[i + 3]
            for k in range(k0, k1):
                b = k - k0
                c, sk = cos[b], sin[b]
                v0, v1, v2, v3 = s0[k + 1], s1[k + 1], s2[k + 1], s3[k + 1]
                r0[k], r1[k], r2[k], r3[k] = c * v0 + sk * x0, c * v1 + sk * x1, c * v2 + sk * x2, c * v3 + sk * x3
                x0, x1, x2, x3 = c * x0 - sk * v0, c * x1 - sk * v1, c * x2 - sk * v2, c * x3 - sk * v3
            x[i], x[i + 1], x[i + 2], x[i + 3] = x0, x1, x2, x3
            i += 4
        for rest in range(i, m):
            row, source = L[rest], L[rest + 1]
            xi = x[rest]
            for k in range(k0, k1):
                b = k - k0
                v = source[k + 1]
                row[k] = cos[b] * v + sin[b] * xi
                xi = cos[b] * xi - sin[b] * v
            x[rest] = xi
    L[m, :n] = 0.0  # the last row, read above as S's last row


@inner(fastmath=_DOT)
def solve(L: np.ndarray, n: int, y: np.ndarray, z: np.ndarray, first: int, out: np.ndarray) -> None:
    """``out[:n] = K^-1 y[:n]`` from the factor: ``z = L^-1 y`` (forward substitution), then
    ``L^-T z`` (backward). ``z[:first]`` is kept from before: a row of ``z`` depends only on the
    factor's rows up to it and ``y``, so where neither changed since, it is the same bit for bit."""
    for j in range(first, n):  # as in append, times the diagonal's reciprocal
        z[j] = (y[j] - dot(L[j], z, j)) * (1.0 / L[j, j])
    for j in range(n):
        out[j] = z[j]
    for i in range(n - 1, -1, -1):
        out[i] *= 1.0 / L[i, i]
        a = out[i]
        row = L[i]
        for j in range(i):
            out[j] -= row[j] * a


_ROWS, POINTS = 3, 16  # a block of rows of L, and the points solved together (see solved_squares)


@inner(fastmath=_FMA)
def _solved_row(lj: np.ndarray, kt: np.ndarray, i0: int, j: int, p0: int) -> None:
    """Row ``j`` of ``L^-1 kt`` at the 16 points from ``p0``, in place, once its terms of the rows
    before ``i0`` are taken off (``lj`` is row ``j`` of ``L``)."""
    t = kt[j, p0:p0 + POINTS]
    a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13, a14, a15 = (
        t[0], t[1], t[2], t[3], t[4], t[5], t[6], t[7], t[8], t[9], t[10], t[11], t[12], t[13], t[14], t[15])
    for i in range(i0, j):
        v, x = kt[i, p0:p0 + POINTS], lj[i]
        a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13, a14, a15 = (
            a0 - x * v[0], a1 - x * v[1], a2 - x * v[2], a3 - x * v[3], a4 - x * v[4], a5 - x * v[5],
            a6 - x * v[6], a7 - x * v[7], a8 - x * v[8], a9 - x * v[9], a10 - x * v[10], a11 - x * v[11],
            a12 - x * v[12], a13 - x * v[13], a14 - x * v[14], a15 - x * v[15])
    x = 1.0 / lj[j]
    t[0], t[1], t[2], t[3], t[4], t[5], t[6], t[7], t[8], t[9], t[10], t[11], t[12], t[13], t[14], t[15] = (
        a0 * x, a1 * x, a2 * x, a3 * x, a4 * x, a5 * x, a6 * x, a7 * x, a8 * x, a9 * x, a10 * x, a11 * x,
        a12 * x, a13 * x, a14 * x, a15 * x)


@inner(fastmath=_FMA)
def solved_squares(L: np.ndarray, n: int, kt: np.ndarray, m: int, out: np.ndarray) -> None:
    """``out[p] = |L^-1 kt[:n, p]|^2`` for ``p < m``, ``m`` a multiple of :data:`POINTS`; ``kt`` (the
    cross-covariances of the points, one row per stored point) is overwritten by ``L^-1 kt``.

    Forward substitution, vectorised over the points: each point's sums run in the order of
    the rows, so a point's result does not depend on the others or on the vector width.
    The rows before a block of :data:`_ROWS` rows are taken off its :data:`POINTS` points in
    registers (3 x 16 accumulators: each load of a row of ``kt`` serves three rows of ``L``,
    each load of ``L`` sixteen points); then the block's own triangle, row by row. A block of
    rows is done for every block of points before the next block of rows: the triangle of one
    block of points (a chain of dependent loads and stores) overlaps the next block's work.
    Written for LLVM's SLP vectoriser (the kernel that calls it is compiled with it,
    :func:`swarmsim.jit.kernel`): the sixteen named lanes are four AVX2 vectors.
    """
    for p in range(m):
        out[p] = 0.0
    j0 = 0
    while j0 < n:
        rows = min(_ROWS, n - j0)
        for p0 in range(0, m, POINTS):
            if rows == _ROWS:  # the block's terms of the rows before it, in registers
                la, lb, lc = L[j0 + 0], L[j0 + 1], L[j0 + 2]
                ta, tb, tc = kt[j0 + 0, p0:p0 + POINTS], kt[j0 + 1, p0:p0 + POINTS], kt[j0 + 2, p0:p0 + POINTS]
                a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13, a14, a15 = (
                    ta[0], ta[1], ta[2], ta[3], ta[4], ta[5], ta[6], ta[7], ta[8], ta[9], ta[10], ta[11],
                    ta[12], ta[13], ta[14], ta[15])
                b0, b1, b2, b3, b4, b5, b6, b7, b8, b9, b10, b11, b12, b13, b14, b15 = (
                    tb[0], tb[1], tb[2], tb[3], tb[4], tb[5], tb[6], tb[7], tb[8], tb[9], tb[10], tb[11],
                    tb[12], tb[13], tb[14], tb[15])
                c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10, c11, c12, c13, c14, c15 = (
                    tc[0], tc[1], tc[2], tc[3], tc[4], tc[5], tc[6], tc[7], tc[8], tc[9], tc[10], tc[11],
                    tc[12], tc[13], tc[14], tc[15])
                for i in range(j0):
                    v = kt[i, p0:p0 + POINTS]
                    w0, w1, w2, w3, w4, w5, w6, w7, w8, w9, w10, w11, w12, w13, w14, w15 = (
                        v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9], v[10], v[11], v[12],
                        v[13], v[14], v[15])
                    x = la[i]
                    a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13, a14, a15 = (
                        a0 - x * w0, a1 - x * w1, a2 - x * w2, a3 - x * w3, a4 - x * w4, a5 - x * w5,
                        a6 - x * w6, a7 - x * w7, a8 - x * w8, a9 - x * w9, a10 - x * w10, a11 - x * w11,
                        a12 - x * w12, a13 - x * w13, a14 - x * w14, a15 - x * w15)
                    x = lb[i]
                    b0, b1, b2, b3, b4, b5, b6, b7, b8, b9, b10, b11, b12, b13, b14, b15 = (
                        b0 - x * w0, b1 - x * w1, b2 - x * w2, b3 - x * w3, b4 - x * w4, b5 - x * w5,
                        b6 - x * w6, b7 - x * w7, b8 - x * w8, b9 - x * w9, b10 - x * w10, b11 - x * w11,
                        b12 - x * w12, b13 - x * w13, b14 - x * w14, b15 - x * w15)
                    x = lc[i]
                    c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10, c11, c12, c13, c14, c15 = (
                        c0 - x * w0, c1 - x * w1, c2 - x * w2, c3 - x * w3, c4 - x * w4, c5 - x * w5,
                        c6 - x * w6, c7 - x * w7, c8 - x * w8, c9 - x * w9, c10 - x * w10, c11 - x * w11,
                        c12 - x * w12, c13 - x * w13, c14 - x * w14, c15 - x * w15)
                ta[0], ta[1], ta[2], ta[3], ta[4], ta[5], ta[6], ta[7], ta[8], ta[9], ta[10], ta[11], ta[12], ta[13], ta[14], ta[15] = (
                    a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13, a14, a15)
                tb[0], tb[1], tb[2], tb[3], tb[4], tb[5], tb[6], tb[7], tb[8], tb[9], tb[10], tb[11], tb[12], tb[13], tb[14], tb[15] = (
                    b0, b1, b2, b3, b4, b5, b6, b7, b8, b9, b10, b11, b12, b13, b14, b15)
                tc[0], tc[1], tc[2], tc[3], tc[4], tc[5], tc[6], tc[7], tc[8], tc[9], tc[10], tc[11], tc[12], tc[13], tc[14], tc[15] = (
                    c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10, c11, c12, c13, c14, c15)
            for j in range(j0, j0 + rows):  # the block's own triangle (all of a last, shorter block)
                _solved_row(L[j], kt, j0 if rows == _ROWS else 0, j, p0)
                t, s = kt[j, p0:p0 + POINTS], out[p0:p0 + POINTS]
                s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10], s[11], s[12], s[13], s[14], s[15] = (
                    s[0] + t[0] * t[0], s[1] + t[1] * t[1], s[2] + t[2] * t[2], s[3] + t[3] * t[3],
                    s[4] + t[4] * t[4], s[5] + t[5] * t[5], s[6] + t[6] * t[6], s[7] + t[7] * t[7],
                    s[8] + t[8] * t[8], s[9] + t[9] * t[9], s[10] + t[10] * t[10], s[11] + t[11] * t[11],
                    s[12] + t[12] * t[12], s[13] + t[13] * t[13], s[14] + t[14] * t[14],
                    s[15] + t[15] * t[15])
        j0 += rows

