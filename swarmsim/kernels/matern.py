"""The Matern kernel, fused with the distance it is a function of, as compiled code.

``exp`` is computed here, not by libm: a call to libm's scalar ``exp`` keeps a loop from
being vectorised (5 ns per value against about 1 ns here). :func:`exp_neg` reduces the
argument by powers of two (Cody-Waite, ``x = k ln 2 + r`` with ``|r| <= ln 2 / 2``) and
evaluates a degree-11 near-minimax polynomial of ``exp(r)`` (error below ``1.7e-17``);
the result is within one unit in the last place of the correctly rounded value (tests
check it against numpy). Arguments below -708 give 0. The power of two is built from
the bits of a float, never by converting a float to a 64-bit integer: AVX2 has no such
conversion, and one in a loop is done lane by lane (the Matern row took 1.6x as long).

``nu`` is passed as a code: 0 for 1/2, 1 for 3/2, 2 for 5/2 (:func:`nu_code`).
"""

from __future__ import annotations

import math

import numpy as np

from swarmsim.jit import inner, kernel

_LOG2E = 1.4426950408889634
_LN2_HI = 6.93147180369123816490e-01  # ln 2 split so that k * _LN2_HI is exact for |k| < 2^20
_LN2_LO = 1.90821492927058770002e-10
# exp(r) on |r| <= ln 2 / 2: the degree-11 polynomial interpolating exp at the Chebyshev nodes
# (near-minimax; its error, computed in 60-digit arithmetic, is below 1.7e-17 relative).
_P = (1.0, 1.0, 0.5000000000000019, 0.1666666666666668, 0.0416666666664881, 0.008333333333319601,
      0.0013888888952314775, 0.00019841269890047113, 2.4801485482328494e-05, 2.755724091857897e-06,
      2.763263963904103e-07, 2.5110037605963777e-08)
_P0, _P1, _P2, _P3, _P4, _P5, _P6, _P7, _P8, _P9, _P10, _P11 = _P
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

    @intrinsic
    def _float_as_bits(typingctx, value):
        """Reinterpret a float64 as the int64 with the same bits."""
        if value != types.float64:
            return None

        def codegen(context, builder, signature, args):
            return builder.bitcast(args[0], ir.IntType(64))

        return types.int64(types.float64), codegen
except ImportError:  # no numba: swarmsim.jit reports it when the kernels are loaded
    _bits_as_float = _float_as_bits = None

# An integer-valued float k with |k| < 2^51, added to 1.5 * 2^52, has the bits of
# _SHIFT_BITS + k: k's integer value without a float-to-integer conversion (AVX2 has
# none for 64-bit integers, so one in a loop is done lane by lane).
_SHIFT = 6755399441055744.0
_SHIFT_BITS = 0x4338000000000000


@inner(fastmath=_FAST)
def exp_neg(x: float) -> float:
    """``exp(x)`` for ``x <= 0`` (within 1 ulp; 0 below -708), written so that loops vectorise."""
    y = max(x, -708.0)
    k = np.floor(y * _LOG2E + 0.5)  # a float: numba's math.floor gives an int64
    r = (y - k * _LN2_HI) - k * _LN2_LO
    p = _P11
    p = p * r + _P10
    p = p * r + _P9
    p = p * r + _P8
    p = p * r + _P7
    p = p * r + _P6
    p = p * r + _P5
    p = p * r + _P4
    p = p * r + _P3
    p = p * r + _P2
    p = p * r + _P1
    p = p * r + _P0
    v = p * _bits_as_float((_float_as_bits(k + _SHIFT) - _SHIFT_BITS + 1023) << 52)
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
    """``out[j] = variance * Matern(|(x, y) - (px[j], py[j])|)`` for ``j < n``.

    Two passes over ``out``: the scaled distances ``s``, then Matern's formula of them (one pass
    with both took 1.15x as long: the square root's and the polynomial's chains of dependent
    operations in one loop leave fewer loop iterations in flight).
    """
    for j in range(n):
        dx = x - px[j]
        dy = y - py[j]
        out[j] = math.sqrt(dx * dx + dy * dy) * scale
    if code == 1:
        for j in range(n):
            s = out[j]
            out[j] = variance * ((1.0 + s) * exp_neg(-s))
    elif code == 2:
        for j in range(n):
            s = out[j]
            out[j] = variance * ((1.0 + s + s * s / 3.0) * exp_neg(-s))
    else:
        for j in range(n):
            out[j] = variance * exp_neg(-out[j])


@inner(fastmath=_FAST)
def decay(t: float, pt: np.ndarray, n: int, rate: float, out: np.ndarray) -> None:
    """``out[j] *= exp(-|t - pt[j]| * rate)`` for ``j < n``: the temporal factor of the kernel
    (``rate = 1 / gp.time_scale``; 0, no time scale, leaves ``out`` as it is)."""
    if rate == 0.0:
        return
    for j in range(n):
        out[j] *= exp_neg(-abs(t - pt[j]) * rate)


@kernel("void(f8[::1], f8, f8, i8, f8[::1])")
def of_distances(dist, scale, variance, code, out):
    """``out = variance * Matern(dist)`` elementwise."""
    for j in range(len(dist)):
        out[j] = variance * matern_of_s(dist[j] * scale, code)
