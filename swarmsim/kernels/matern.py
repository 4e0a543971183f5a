"""The Matern kernel, fused with the distance it is a function of, as compiled code.

``exp`` is computed here, not by libm: a call to libm's scalar ``exp`` keeps a loop from
being vectorised (5 ns per value against about 1 ns here). :func:`exp_neg` reduces the
argument by powers of two (Cody-Waite, ``x = k ln 2 + r`` with ``|r| <= ln 2 / 2``) and
evaluates the degree-13 Taylor polynomial of ``exp(r)``, whose truncation error is below
``4e-18``; it is within one unit in the last place of the correctly rounded value (tests
check it against numpy). Arguments below -708 give 0.

``nu`` is passed as a code: 0 for 1/2, 1 for 3/2, 2 for 5/2 (:func:`nu_code`).
"""

from __future__ import annotations

import math

import numpy as np

from swarmsim.jit import inner, kernel

_LOG2E = 1.4426950408889634
_LN2_HI = 6.93147180369123816490e-01  # ln 2 split so that k * _LN2_HI is exact for |k| < 2^20
_LN2_LO = 1.90821492927058770002e-10
_C = [1.0 / math.factorial(k) for k in range(14)]
_C2, _C3, _C4, _C5, _C6, _C7, _C8, _C9, _C10, _C11, _C12, _C13 = _C[2:]
_FAST = {"contract"}  # fused multiply-adds; no reassociation, no assumptions about NaN or inf


def nu_code(nu: float) -> int:
    """The code of Matern's ``nu`` in these kernels."""
    return {0.5: 0, 1.5: 1, 2.5: 2}[nu]


def scale_of(nu: float, length_scale: float) -> float:
    """``sqrt(2 nu) / length_scale``: the factor that turns a distance into Matern's ``s``."""
    return math.sqrt(2.0 * nu) / length_scale


try:
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def _bits_as_float(typingctx, bits):
        """Reinterpret an int64 as the float64 with the same bits."""
        if bits != types.int64:
            return None

        def codegen(context, builder, signature, args):
            return builder.bitcast(args[0], ir.DoubleType())

        return types.float64(types.int64), codegen
except ImportError:  # no numba: swarmsim.jit reports it when the kernels are loaded
    _bits_as_float = None


@inner(fastmath=_FAST)
def exp_neg(x: float) -> float:
    """``exp(x)`` for ``x <= 0`` (within 1 ulp; 0 below -708), written so that loops vectorise."""
    y = max(x, -708.0)
    k = math.floor(y * _LOG2E + 0.5)
    r = (y - k * _LN2_HI) - k * _LN2_LO
    p = _C13
    p = p * r + _C12
    p = p * r + _C11
    p = p * r + _C10
    p = p * r + _C9
    p = p * r + _C8
    p = p * r + _C7
    p = p * r + _C6
    p = p * r + _C5
    p = p * r + _C4
    p = p * r + _C3
    p = p * r + _C2
    p = p * r + 1.0
    p = p * r + 1.0
    v = p * _bits_as_float((np.int64(k) + 1023) << 52)
    return v if x >= -708.0 else 0.0


@inner(fastmath=_FAST)
def matern_of_s(s: float, code: int) -> float:
    """Matern's correlation at ``s = sqrt(2 nu) d / l``."""
    e = exp_neg(-s)
    if code == 1:
        return (1.0 + s) * e
    if code == 2:
        return (1.0 + s + s * s / 3.0) * e
    return e


@inner(fastmath=_FAST)
def row(x: float, y: float, px: np.ndarray, py: np.ndarray, n: int, scale: float, variance: float,
        code: int, out: np.ndarray) -> None:
    """``out[j] = variance * Matern(|(x, y) - (px[j], py[j])|)`` for ``j < n``."""
    if code == 1:
        for j in range(n):
            dx = x - px[j]
            dy = y - py[j]
            s = math.sqrt(dx * dx + dy * dy) * scale
            out[j] = variance * ((1.0 + s) * exp_neg(-s))
    elif code == 2:
        for j in range(n):
            dx = x - px[j]
            dy = y - py[j]
            s = math.sqrt(dx * dx + dy * dy) * scale
            out[j] = variance * ((1.0 + s + s * s / 3.0) * exp_neg(-s))
    else:
        for j in range(n):
            dx = x - px[j]
            dy = y - py[j]
            s = math.sqrt(dx * dx + dy * dy) * scale
            out[j] = variance * exp_neg(-s)


@kernel("void(f8[::1], f8, f8, i8, f8[::1])")
def of_distances(dist, scale, variance, code, out):
    """``out = variance * Matern(dist)`` elementwise."""
    for j in range(len(dist)):
        out[j] = variance * matern_of_s(dist[j] * scale, code)
